//! The two links to the rig behind one trait: UDP and serial.
//!
//! Both are used without blocking: the loops sleep to their deadline, then
//! take whatever has arrived. A datagram transport hands over one datagram
//! per read, so the reader can decode each on its own.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::Duration;

use crate::clock::{Clock, RealClock};

use crate::protocol::{self, Decoder, Frame, MAX_FRAME};
use crate::Error;

pub trait Transport: Send {
    /// Sends one encoded frame. A link that is gone may drop it silently:
    /// the other side finds out by the silence.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Reads what has arrived without waiting; `Ok(0)` when nothing has.
    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<usize>;
    /// Whether each read returns exactly one datagram.
    fn is_datagram(&self) -> bool;
    /// For messages: `udp://127.0.0.1:9000`, `serial:///dev/ttyACM0`.
    fn describe(&self) -> String;
}

/// Transport plus decoder plus the clock of the side that holds it:
/// frames in, frames out, and the time they are stamped and waited with.
pub struct Link {
    pub transport: Box<dyn Transport>,
    pub decoder: Decoder,
    seq: u32,
    clock: Arc<dyn Clock>,
    buf: [u8; 2048],
}

impl Link {
    /// A link on this machine's real clock (starting now).
    pub fn new(transport: Box<dyn Transport>) -> Self {
        Link::with_clock(transport, RealClock::new())
    }

    /// A link on `clock` (a simulated one, for the simulated link).
    pub fn with_clock(transport: Box<dyn Transport>, clock: Arc<dyn Clock>) -> Self {
        Link { transport, decoder: Decoder::new(), seq: 0, clock, buf: [0; 2048] }
    }

    /// The clock this side's loops run on.
    pub fn clock(&self) -> Arc<dyn Clock> {
        self.clock.clone()
    }

    /// Microseconds on this side's clock.
    pub fn now_us(&self) -> u64 {
        self.clock.now().as_micros() as u64
    }

    /// Sends a message with the next sequence number; returns that number.
    pub fn send(&mut self, msg: protocol::Message) -> io::Result<u32> {
        self.seq = self.seq.wrapping_add(1).max(1);
        let f = Frame { seq: self.seq, time_us: self.now_us(), msg };
        self.transport.send(&protocol::encode(&f))?;
        Ok(self.seq)
    }

    /// Sends raw bytes (fault injection).
    pub fn send_raw(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.transport.send(bytes)
    }

    /// Every valid frame that has arrived, in order of arrival.
    pub fn poll(&mut self, out: &mut Vec<Frame>) -> io::Result<()> {
        loop {
            let n = self.transport.try_recv(&mut self.buf)?;
            if n == 0 {
                break;
            }
            if self.transport.is_datagram() {
                self.decoder.clear();
            }
            self.decoder.push(&self.buf[..n]);
            while let Some(f) = self.decoder.next_frame() {
                out.push(f);
            }
        }
        Ok(())
    }

    /// Waits up to `timeout` for the first valid frame that `want` accepts.
    pub fn wait_for(&mut self, timeout: Duration, want: impl Fn(&Frame) -> bool) -> io::Result<Option<Frame>> {
        let end = self.clock.now() + timeout;
        let mut frames = Vec::new();
        loop {
            frames.clear();
            self.poll(&mut frames)?;
            if let Some(f) = frames.into_iter().find(|f| want(f)) {
                return Ok(Some(f));
            }
            frames = Vec::new();
            if self.clock.now() >= end {
                return Ok(None);
            }
            self.clock.sleep(Duration::from_micros(200));
        }
    }
}

/// Errors that mean "nothing to read now" or "peer not there (yet)".
fn is_quiet(e: &io::Error) -> bool {
    matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::ConnectionRefused | io::ErrorKind::Interrupted)
}

/// UDP. The host side is connected to the rig's address; the rig side
/// answers whoever sent to it last.
pub struct UdpTransport {
    socket: UdpSocket,
    /// Where sends go; for the rig side, the last sender.
    peer: Option<SocketAddr>,
    connected: bool,
    local: SocketAddr,
}

impl UdpTransport {
    /// Host side: talks to the rig at `rig`.
    pub fn connect(rig: SocketAddr) -> io::Result<Self> {
        let bind: SocketAddr = if rig.is_ipv4() { "0.0.0.0:0".parse().unwrap() } else { "[::]:0".parse().unwrap() };
        let bind = if rig.ip().is_loopback() { SocketAddr::new(rig.ip(), 0) } else { bind };
        let socket = UdpSocket::bind(bind)?;
        socket.connect(rig)?;
        socket.set_nonblocking(true)?;
        let local = socket.local_addr()?;
        Ok(UdpTransport { socket, peer: Some(rig), connected: true, local })
    }

    /// Rig side: listens on `addr` (port 0 picks a free port).
    pub fn bind(addr: SocketAddr) -> io::Result<Self> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_nonblocking(true)?;
        let local = socket.local_addr()?;
        Ok(UdpTransport { socket, peer: None, connected: false, local })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// The address the last datagram came from (rig side).
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }
}

impl Transport for UdpTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        let r = match (self.connected, self.peer) {
            (true, _) => self.socket.send(bytes).map(|_| ()),
            (false, Some(p)) => self.socket.send_to(bytes, p).map(|_| ()),
            (false, None) => Ok(()),
        };
        match r {
            Err(e) if is_quiet(&e) => Ok(()),
            r => r,
        }
    }

    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        loop {
            let r = if self.connected {
                self.socket.recv(buf)
            } else {
                self.socket.recv_from(buf).map(|(n, from)| {
                    self.peer = Some(from);
                    n
                })
            };
            match r {
                // An empty datagram carries nothing; read on.
                Ok(0) => continue,
                Ok(n) => return Ok(n),
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => continue,
                Err(e) if is_quiet(&e) => return Ok(0),
                Err(e) => return Err(e),
            }
        }
    }

    fn is_datagram(&self) -> bool {
        true
    }

    fn describe(&self) -> String {
        match (self.connected, self.peer) {
            (true, Some(p)) => format!("udp://{p}"),
            _ => format!("udp://{} (listening)", self.local),
        }
    }
}

/// A serial port (USB CDC-ACM to a microcontroller, or a pseudo-terminal).
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
    name: String,
}

impl SerialTransport {
    pub fn open(path: &str, baud: u32) -> io::Result<Self> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(0))
            .open()
            .map_err(|e| io::Error::other(format!("cannot open serial port {path}: {e}")))?;
        Ok(SerialTransport { port, name: path.to_string() })
    }

    pub fn from_port(port: Box<dyn serialport::SerialPort>, name: &str) -> Self {
        SerialTransport { port, name: name.to_string() }
    }

    /// A connected pseudo-terminal pair (rig end, host end) and the host
    /// end's device path, for testing the serial path without hardware.
    pub fn pty_pair() -> io::Result<(SerialTransport, SerialTransport, String)> {
        let (master, slave) = serialport::TTYPort::pair().map_err(|e| io::Error::other(format!("openpty: {e}")))?;
        let name = serialport::SerialPort::name(&slave).unwrap_or_else(|| "pty".into());
        Ok((SerialTransport::from_port(Box::new(master), "pty-master"), SerialTransport::from_port(Box::new(slave), &name), name))
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)
    }

    fn try_recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let avail = self.port.bytes_to_read().map_err(|e| io::Error::other(e.to_string()))? as usize;
        if avail == 0 {
            return Ok(0);
        }
        let n = avail.min(buf.len());
        match self.port.read(&mut buf[..n]) {
            Ok(n) => Ok(n),
            Err(e) if is_quiet(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn is_datagram(&self) -> bool {
        false
    }

    fn describe(&self) -> String {
        format!("serial://{}", self.name)
    }
}

/// Where the rig is: `udp://HOST:PORT`, `serial:///dev/ttyACM0[?baud=N]`,
/// or `sim://?KEY=VALUE&...`: a virtual rig in this process, on a
/// simulated clock and link (see [`crate::sim::SimSpec`]).
#[derive(Debug, Clone, PartialEq)]
pub enum RigAddress {
    Udp(SocketAddr),
    Serial { path: String, baud: u32 },
    Sim(Box<crate::sim::SimSpec>),
}

impl std::str::FromStr for RigAddress {
    type Err = Error;
    /// A bad address is an [`Error::Config`] whose field is the address.
    fn from_str(s: &str) -> crate::Result<Self> {
        let bad = |message: String| Error::config(format!("rig address {s}"), message);
        if let Some(rest) = s.strip_prefix("udp://") {
            let addr = rest.parse::<SocketAddr>().map_err(|e| bad(format!("{e} (expected udp://127.0.0.1:PORT)")))?;
            Ok(RigAddress::Udp(addr))
        } else if let Some(rest) = s.strip_prefix("serial://") {
            let (path, baud) = match rest.split_once("?baud=") {
                Some((p, b)) => (p, b.parse::<u32>().map_err(|e| bad(format!("baud: {e}")))?),
                None => (rest, 921_600),
            };
            if path.is_empty() {
                return Err(bad("no device path (expected serial:///dev/ttyACM0)".into()));
            }
            Ok(RigAddress::Serial { path: path.to_string(), baud })
        } else if let Some(rest) = s.strip_prefix("sim://") {
            Ok(RigAddress::Sim(Box::new(rest.parse::<crate::sim::SimSpec>().map_err(|e| bad(e.to_string()))?)))
        } else {
            Err(bad("expected udp://HOST:PORT or serial:///dev/PATH".into()))
        }
    }
}

impl RigAddress {
    /// The host end's transport (for a real link; `sim://` has none of its
    /// own: use [`RigAddress::connect`]).
    pub fn open(&self) -> io::Result<Box<dyn Transport>> {
        Ok(match self {
            RigAddress::Udp(a) => Box::new(UdpTransport::connect(*a)?),
            RigAddress::Serial { path, baud } => Box::new(SerialTransport::open(path, *baud)?),
            RigAddress::Sim(_) => return Err(io::Error::other("a sim:// rig has no transport of its own: connect() it")),
        })
    }

    /// The host's link to the rig, on the rig's clock: the real clock for
    /// UDP and serial, the simulation's virtual clock for `sim://`. A
    /// transport that cannot be opened is an [`Error::Link`]; a `sim://`
    /// spec the virtual rig refuses keeps its own error.
    pub fn connect(&self) -> crate::Result<Link> {
        match self {
            RigAddress::Sim(spec) => crate::sim::Sim::start(spec).map(|s| s.host_link),
            _ => Ok(Link::new(self.open().map_err(|e| Error::Link(e.to_string()))?)),
        }
    }
}

/// Longest frame, for buffers.
pub const FRAME_BUF: usize = MAX_FRAME;
