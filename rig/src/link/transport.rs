//! The two real links to the rig behind one trait: UDP and serial (the
//! simulated link implements the same trait, in the virtual rig's layer).
//!
//! Both are used without blocking: the loops sleep to their deadline, then
//! take whatever has arrived. A datagram transport hands over one datagram
//! per read, so the reader can decode each on its own.

use std::io::{self, Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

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
    /// Where the last datagram read came from (`None`: a line with one peer).
    fn source(&self) -> Option<SocketAddr> {
        None
    }
    /// Sends to `to` rather than to the peer (the rig's refusals).
    fn send_to(&mut self, bytes: &[u8], _to: Option<SocketAddr>) -> io::Result<()> {
        self.send(bytes)
    }
    /// Where the rig side's sends go: the session's holder, set by the
    /// link's guard (`None`: nowhere). A line with one peer ignores it.
    fn set_peer(&mut self, _peer: Option<SocketAddr>) {}
}

/// Errors that mean "nothing to read now" or "peer not there (yet)".
fn is_quiet(e: &io::Error) -> bool {
    matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::ConnectionRefused | io::ErrorKind::Interrupted)
}

/// UDP. The host side is connected to the rig's address (the kernel
/// drops datagrams from anywhere else); the rig side sends to the
/// session's holder only, which its link's guard sets.
pub struct UdpTransport {
    socket: UdpSocket,
    /// Where sends go; for the rig side, the session's holder.
    peer: Option<SocketAddr>,
    connected: bool,
    local: SocketAddr,
    /// Where the last datagram came from.
    last_source: Option<SocketAddr>,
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
        Ok(UdpTransport { socket, peer: Some(rig), connected: true, local, last_source: Some(rig) })
    }

    /// Rig side: listens on `addr` (port 0 picks a free port).
    pub fn bind(addr: SocketAddr) -> io::Result<Self> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_nonblocking(true)?;
        let local = socket.local_addr()?;
        Ok(UdpTransport { socket, peer: None, connected: false, local, last_source: None })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Where sends go: the rig, or the session's holder (rig side).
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
                    self.last_source = Some(from);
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

    fn source(&self) -> Option<SocketAddr> {
        self.last_source
    }

    fn send_to(&mut self, bytes: &[u8], to: Option<SocketAddr>) -> io::Result<()> {
        match (self.connected, to) {
            (false, Some(to)) => match self.socket.send_to(bytes, to) {
                Err(e) if is_quiet(&e) => Ok(()),
                r => r.map(|_| ()),
            },
            _ => self.send(bytes),
        }
    }

    fn set_peer(&mut self, peer: Option<SocketAddr>) {
        if !self.connected {
            self.peer = peer;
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
