//! The simulated link: an in-memory network with one queue per direction,
//! its faults (loss, duplicates, damage, delay, jitter, a cut) applied to
//! every datagram, and its two ends as transports. Its time is the
//! simulation's, read from a shared counter.
//!
//! Datagrams carry a source address, as UDP's do: the host sends from
//! [`HOST_ADDR`], the rig from [`RIG_ADDR`]. A third party (the attacker
//! of the harness, [`super::attacker`]) puts datagrams on the wire with any
//! source it likes, and reads what the rig sends to an address other than
//! the host's (its inbox): the rig's readings must never land there.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crate::check::{within, MAX_SECONDS};
use crate::error::Result;
use crate::link::transport::Transport;
use super::dice::Dice;

/// Faults of the link itself (on top of the virtual rig's own
/// `FaultPlan`), applied to every datagram in either direction.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LinkFaults {
    pub loss_probability: f64,
    pub duplicate_probability: f64,
    /// Probability of flipping one byte of a datagram.
    pub corrupt_probability: f64,
    /// Delay of every datagram, s, plus a uniform jitter in [0, jitter_s]
    /// (a jitter longer than the gap between datagrams reorders them).
    pub delay_s: f64,
    pub jitter_s: f64,
    /// The link is cut (both ways) from `.0` for `.1` seconds.
    pub cut: Option<(f64, f64)>,
    pub seed: u64,
}

impl LinkFaults {
    pub fn validate(&self) -> Result<()> {
        within("link_loss", self.loss_probability, 0.0, 1.0, "")?;
        within("link_duplicate", self.duplicate_probability, 0.0, 1.0, "")?;
        within("link_corrupt", self.corrupt_probability, 0.0, 1.0, "")?;
        within("link_delay", self.delay_s, 0.0, 10.0, "s")?;
        within("link_jitter", self.jitter_s, 0.0, 10.0, "s")?;
        if let Some((a, d)) = self.cut {
            within("link_cut_at", a, 0.0, MAX_SECONDS, "s")?;
            within("link_cut_s", d, 0.0, MAX_SECONDS, "s")?;
        }
        Ok(())
    }
}

/// Which end of the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Host,
    Rig,
}

/// The host's address on the simulated network.
pub const HOST_ADDR: SocketAddr = SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::new(10, 0, 0, 1)), 40001);
/// The rig's.
pub const RIG_ADDR: SocketAddr = SocketAddr::new(std::net::IpAddr::V4(std::net::Ipv4Addr::new(10, 0, 0, 2)), 9000);

struct Packet {
    at: Duration,
    order: u64,
    bytes: Vec<u8>,
    /// The source address it claims.
    from: SocketAddr,
}

/// The in-memory network: one queue per direction, with the link's faults.
pub(crate) struct Net {
    faults: LinkFaults,
    dice: Dice,
    /// Datagrams on their way to the host (0) and to the rig (1).
    queues: [Vec<Packet>; 2],
    order: u64,
    /// Datagrams the link dropped, duplicated, damaged (for the harness).
    pub dropped: u64,
    /// What the rig sent to addresses other than the host's: (to, bytes).
    pub elsewhere: Vec<(SocketAddr, Vec<u8>)>,
    /// Every datagram put on the wire to the rig or the host, with its
    /// direction (what an eavesdropper records and replays).
    pub wire: Vec<(Side, Vec<u8>)>,
    /// Whether to keep [`Net::wire`] (an attacker listens).
    pub record_wire: bool,
}

fn queue_of(to: Side) -> usize {
    match to {
        Side::Host => 0,
        Side::Rig => 1,
    }
}

impl Net {
    /// A network with `faults`, rolling its dice from their seed.
    pub(crate) fn new(faults: LinkFaults) -> Net {
        let dice = Dice(faults.seed);
        Net { faults, dice, queues: [Vec::new(), Vec::new()], order: 0, dropped: 0, elsewhere: Vec::new(), wire: Vec::new(), record_wire: false }
    }

    /// A datagram from the rig to `to`: to the host over the faulty link,
    /// anywhere else into [`Net::elsewhere`].
    pub(crate) fn send_from_rig(&mut self, to: SocketAddr, bytes: &[u8], now: Duration) {
        if to == HOST_ADDR {
            self.send(Side::Rig, bytes, now);
        } else {
            self.elsewhere.push((to, bytes.to_vec()));
        }
    }

    /// A third party's datagram to `to`, claiming source `from`; it
    /// arrives at once (the attacker sits next to its target).
    pub(crate) fn inject(&mut self, to: Side, from: SocketAddr, bytes: &[u8], now: Duration) {
        self.order += 1;
        self.queues[queue_of(to)].push(Packet { at: now, order: self.order, bytes: bytes.to_vec(), from });
    }

    pub(crate) fn send(&mut self, from: Side, bytes: &[u8], now: Duration) {
        let f = &self.faults;
        let now_s = now.as_secs_f64();
        let cut = f.cut.is_some_and(|(a, d)| now_s >= a && now_s < a + d);
        let (loss, dup, corrupt, delay_s, jitter_s) = (f.loss_probability, f.duplicate_probability, f.corrupt_probability, f.delay_s, f.jitter_s);
        if cut || (loss > 0.0 && self.dice.next_f64() < loss) {
            self.dropped += 1;
            return;
        }
        let mut bytes = bytes.to_vec();
        if corrupt > 0.0 && self.dice.next_f64() < corrupt && !bytes.is_empty() {
            let i = (self.dice.next_f64() * bytes.len() as f64) as usize % bytes.len();
            bytes[i] ^= 0x10;
        }
        let copies = if dup > 0.0 && self.dice.next_f64() < dup { 2 } else { 1 };
        let (to, source) = match from {
            Side::Host => (Side::Rig, HOST_ADDR),
            Side::Rig => (Side::Host, RIG_ADDR),
        };
        if self.record_wire {
            self.wire.push((to, bytes.clone()));
        }
        for _ in 0..copies {
            let extra = delay_s + jitter_s * if jitter_s > 0.0 { self.dice.next_f64() } else { 0.0 };
            self.order += 1;
            self.queues[queue_of(to)].push(Packet { at: now + Duration::from_secs_f64(extra), order: self.order, bytes: bytes.clone(), from: source });
        }
    }

    /// The earliest datagram for `to` that has arrived by `now`, and its source.
    pub(crate) fn recv(&mut self, to: Side, now: Duration, buf: &mut [u8]) -> (usize, Option<SocketAddr>) {
        let q = &mut self.queues[queue_of(to)];
        let next = q.iter().enumerate().filter(|(_, p)| p.at <= now).min_by_key(|(_, p)| (p.at, p.order)).map(|(i, _)| i);
        match next {
            Some(i) => {
                let p = q.swap_remove(i);
                let n = p.bytes.len().min(buf.len());
                buf[..n].copy_from_slice(&p.bytes[..n]);
                (n, Some(p.from))
            }
            None => (0, None),
        }
    }

    pub(crate) fn next_arrival(&self, to: Side) -> Option<Duration> {
        self.queues[queue_of(to)].iter().map(|p| p.at).min()
    }
}

/// One end of the in-memory link.
pub struct SimTransport {
    net: Arc<Mutex<Net>>,
    side: Side,
    time: Arc<AtomicU64>,
    /// The source of the last datagram read.
    source: Option<SocketAddr>,
    /// Where the rig end sends (the session's holder; the host end always sends to the rig).
    peer: Option<SocketAddr>,
}

pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

pub(crate) fn load(time: &AtomicU64) -> Duration {
    Duration::from_nanos(time.load(Ordering::Relaxed))
}

impl SimTransport {
    /// The `side` end of `net`, on the simulation's time.
    pub(crate) fn new(net: Arc<Mutex<Net>>, side: Side, time: Arc<AtomicU64>) -> SimTransport {
        SimTransport { net, side, time, source: None, peer: None }
    }
}

impl Transport for SimTransport {
    fn send(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        let peer = self.peer;
        self.send_to(bytes, peer)
    }

    fn try_recv(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let (n, from) = lock(&self.net).recv(self.side, load(&self.time), buf);
        if n > 0 {
            self.source = from;
        }
        Ok(n)
    }

    fn source(&self) -> Option<SocketAddr> {
        self.source
    }

    fn send_to(&mut self, bytes: &[u8], to: Option<SocketAddr>) -> std::io::Result<()> {
        let now = load(&self.time);
        match (self.side, to) {
            (Side::Host, _) => lock(&self.net).send(Side::Host, bytes, now),
            (Side::Rig, Some(to)) => lock(&self.net).send_from_rig(to, bytes, now),
            // No session: the rig's sends go nowhere.
            (Side::Rig, None) => {}
        }
        Ok(())
    }

    fn set_peer(&mut self, peer: Option<SocketAddr>) {
        self.peer = peer;
    }

    fn is_datagram(&self) -> bool {
        true
    }

    fn describe(&self) -> String {
        "sim:// (virtual rig, virtual time)".into()
    }
}
