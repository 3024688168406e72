//! Where the rig is, and how to reach it: the only module that composes
//! the real links (UDP, serial) and the virtual rig (in virtual time behind
//! `sim://`, or served on a loopback port). Everything below it takes a
//! [`Link`] and cannot tell which it got.

use std::io;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::link::clock::RealClock;
use crate::link::framed::Link;
use crate::link::guard::{choose_security, Role};
use crate::link::transport::{SerialTransport, Transport, UdpTransport};
use crate::r#virtual::config::VirtualRigConfig;
use crate::r#virtual::rig_episode::EpisodeRecord;
use crate::r#virtual::serve::spawn_virtual_rig;
use crate::r#virtual::spec::SimSpec;
use crate::r#virtual::world::Sim;

/// Where the rig is: `udp://HOST:PORT`, `serial:///dev/ttyACM0[?baud=N]`,
/// or `sim://?KEY=VALUE&...`: a virtual rig in this process, on a
/// simulated clock and link (see [`SimSpec`]).
#[derive(Debug, Clone, PartialEq)]
pub enum RigAddress {
    Udp(SocketAddr),
    Serial { path: String, baud: u32 },
    Sim(Box<SimSpec>),
}

impl std::str::FromStr for RigAddress {
    type Err = Error;
    /// A bad address is an [`Error::Config`] whose field is the address.
    fn from_str(s: &str) -> Result<Self> {
        let bad = |message: String| Error::config(format!("rig address {s}"), message);
        if let Some(rest) = s.strip_prefix("udp://") {
            let addr = rest.parse::<SocketAddr>().map_err(|e| bad(format!("{e} (expected udp://127.0.0.1:PORT)")))?;
            Ok(RigAddress::Udp(addr))
        } else if let Some(rest) = s.strip_prefix("serial://") {
            let (path, baud) = match rest.split_once("?baud=") {
                Some((p, b)) => (p, parse_baud(b).map_err(bad)?),
                None => (rest, 921_600),
            };
            if path.is_empty() {
                return Err(bad("no device path (expected serial:///dev/ttyACM0)".into()));
            }
            Ok(RigAddress::Serial { path: path.to_string(), baud })
        } else if let Some(rest) = s.strip_prefix("sim://") {
            Ok(RigAddress::Sim(Box::new(rest.parse::<SimSpec>().map_err(|e| bad(e.to_string()))?)))
        } else {
            Err(bad("expected udp://HOST:PORT or serial:///dev/PATH".into()))
        }
    }
}

/// A serial line's baud rate: 1 to 12 Mbaud (0 is no rate at all, and
/// the port would open at whatever the driver chose).
fn parse_baud(b: &str) -> std::result::Result<u32, String> {
    match b.parse::<u32>() {
        Ok(v) if (1..=MAX_BAUD).contains(&v) => Ok(v),
        Ok(v) => Err(format!("baud: must be in [1, {MAX_BAUD}], got {v}")),
        Err(e) => Err(format!("baud: must be in [1, {MAX_BAUD}], got `{b}`: {e}")),
    }
}

/// Fastest serial line the host opens, baud.
const MAX_BAUD: u32 = 12_000_000;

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
    /// UDP and serial, the simulation's virtual clock for `sim://`, and
    /// the line that says how it is secured. A real link is signed with
    /// the key file `key` names (default: the default key file) or
    /// `unsigned`; a `sim://` rig has its own key (or `unsigned=1`). A
    /// transport that cannot be opened is an [`Error::Link`]; a `sim://`
    /// spec the virtual rig refuses keeps its own error.
    pub fn connect(&self, key: Option<&Path>, unsigned: bool) -> Result<(Link, String)> {
        match self {
            RigAddress::Sim(spec) => Sim::start(spec).map(|s| {
                let line = format!("link: {} (the simulation's own)", s.host_link.guard.security().describe());
                (s.host_link, line)
            }),
            _ => {
                let (security, line) = choose_security(key, unsigned, false)?;
                let t = self.open().map_err(|e| Error::Link(e.to_string()))?;
                Ok((Link::secured(t, RealClock::new(), security, Role::Host), line))
            }
        }
    }
}

/// A virtual rig served on a fresh loopback UDP port (tests, benchmarks).
pub struct Loopback {
    /// Where it listens: connect a host's `UdpTransport` here.
    pub addr: std::net::SocketAddr,
    /// Set to end the serving thread.
    pub stop: Arc<AtomicBool>,
    pub thread: std::thread::JoinHandle<Result<Vec<EpisodeRecord>>>,
}

impl Loopback {
    /// The rig's address as a `--rig` URL.
    pub fn url(&self) -> String {
        format!("udp://{}", self.addr)
    }
}

/// Starts the virtual rig (`serve_virtual_rig`) on a fresh loopback UDP port, on its own thread.
pub fn spawn_loopback(config: VirtualRigConfig) -> std::io::Result<Loopback> {
    let server = UdpTransport::bind(([127, 0, 0, 1], 0).into())?;
    let addr = server.local_addr();
    let stop = Arc::new(AtomicBool::new(false));
    let thread = spawn_virtual_rig(config, Box::new(server), stop.clone());
    Ok(Loopback { addr, stop, thread })
}
