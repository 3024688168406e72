//! The simulated link: an in-memory network with one queue per direction,
//! its faults (loss, duplicates, damage, delay, jitter, a cut) applied to
//! every datagram, and its two ends as transports. Its time is the
//! simulation's, read from a shared counter.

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

struct Packet {
    at: Duration,
    order: u64,
    bytes: Vec<u8>,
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
        Net { faults, dice, queues: [Vec::new(), Vec::new()], order: 0, dropped: 0 }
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
        let to = match from {
            Side::Host => Side::Rig,
            Side::Rig => Side::Host,
        };
        for _ in 0..copies {
            let extra = delay_s + jitter_s * if jitter_s > 0.0 { self.dice.next_f64() } else { 0.0 };
            self.order += 1;
            self.queues[queue_of(to)].push(Packet { at: now + Duration::from_secs_f64(extra), order: self.order, bytes: bytes.clone() });
        }
    }

    /// The earliest datagram for `to` that has arrived by `now`.
    pub(crate) fn recv(&mut self, to: Side, now: Duration, buf: &mut [u8]) -> usize {
        let q = &mut self.queues[queue_of(to)];
        let next = q.iter().enumerate().filter(|(_, p)| p.at <= now).min_by_key(|(_, p)| (p.at, p.order)).map(|(i, _)| i);
        match next {
            Some(i) => {
                let p = q.swap_remove(i);
                let n = p.bytes.len().min(buf.len());
                buf[..n].copy_from_slice(&p.bytes[..n]);
                n
            }
            None => 0,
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
        SimTransport { net, side, time }
    }
}

impl Transport for SimTransport {
    fn send(&mut self, bytes: &[u8]) -> std::io::Result<()> {
        lock(&self.net).send(self.side, bytes, load(&self.time));
        Ok(())
    }

    fn try_recv(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        Ok(lock(&self.net).recv(self.side, load(&self.time), buf))
    }

    fn is_datagram(&self) -> bool {
        true
    }

    fn describe(&self) -> String {
        "sim:// (virtual rig, virtual time)".into()
    }
}
