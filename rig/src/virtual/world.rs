//! The rig stack in virtual time: a virtual rig ([`RigMachine`]) behind an
//! in-memory link with scheduled faults, on a clock that advances only
//! when the host waits on it.
//!
//! Everything runs on the host's thread: when the host loop sleeps or
//! spins on its [`SimClock`], the clock runs the rig and the link up to the
//! time it waits for, then returns. The host loop takes the same
//! [`Link`] it takes for UDP or serial and cannot tell the difference; a
//! busy machine changes nothing (no real time is read), and one seed
//! replays one run exactly. Host stalls are scheduled: a wait that reaches
//! a stall's start returns only at its end, as a descheduled thread does.
//! So are the virtual rig's: a wake that falls in one happens at its end,
//! as the real-time virtual rig's thread wakes on a loaded machine.
//!
//! `sim://?KEY=VALUE&...` ([`SimSpec`]) opens one from a rig address, so
//! `cartpend.RigEnv("sim://?initial=0,0,0.05,0&assist=0.5")` and
//! `cartpend-rig deploy --rig sim://` run in virtual time.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use crate::error::{Error, Result};
use crate::link::clock::Clock;
use crate::link::framed::Link;
use crate::link::guard::Role;
use super::attacker::Attacker;
use super::machine::RigMachine;
use super::net::{lock, load, Net, Side, SimTransport};
use super::rig_episode::EpisodeRecord;
use super::spec::{SimSpec, Stall};

/// The rig side's view of the virtual time: it reads it, never waits on
/// it (the world runs the rig machine at its wake times).
struct TimeView(Arc<AtomicU64>);

impl Clock for TimeView {
    fn now(&self) -> Duration {
        load(&self.0)
    }
    fn sleep_until(&self, _t: Duration) {}
    fn sleep(&self, _d: Duration) {}
    fn pause(&self, _until: Duration) {}
    fn is_virtual(&self) -> bool {
        true
    }
}

/// The rig, its end of the link and the host's and the rig's stall schedules.
pub struct World {
    pub rig: RigMachine,
    rig_link: Link,
    net: Arc<Mutex<Net>>,
    stalls: Vec<Stall>,
    /// The rig's stalls, by start.
    rig_stalls: Vec<Stall>,
    /// The rig machine's first error (it then stops).
    pub error: Option<Error>,
    /// Sum of the host stalls taken, s.
    pub stalled_s: f64,
    attacker: Option<Attacker>,
}

impl World {
    /// Runs the rig and the link up to `target`.
    fn advance_to(&mut self, time: &AtomicU64, target: Duration) {
        loop {
            let now = load(time);
            if self.rig.finished() || self.error.is_some() {
                break;
            }
            let wake_at = self.rig_wake_at(now);
            let attack = self.attacker.as_ref().and_then(|a| a.next_at()).filter(|t| *t <= wake_at);
            let next = attack.unwrap_or(wake_at);
            if next > target {
                break;
            }
            let at = next.max(now);
            time.store(at.as_nanos() as u64, Ordering::Relaxed);
            if let (Some(a), Some(_)) = (self.attacker.as_mut(), attack) {
                a.act(at, &mut lock(&self.net));
                continue;
            }
            if let Err(e) = self.rig.wake(at, &mut self.rig_link, false) {
                self.error = Some(e);
            }
        }
        if target > load(time) {
            time.store(target.as_nanos() as u64, Ordering::Relaxed);
        }
    }

    /// A wait until `target` that reaches a scheduled stall ends after it.
    fn stalled(&mut self, target: Duration) -> Duration {
        let mut t = target;
        while let Some(s) = self.stalls.first().copied() {
            if Duration::from_secs_f64(s.at_s) > t {
                break;
            }
            self.stalls.remove(0);
            self.stalled_s += s.length_s;
            t = t.max(Duration::from_secs_f64(s.at_s + s.length_s));
        }
        t
    }

    /// When the rig machine runs next: when it asks to, or, if that falls
    /// in one of its stalls, at the stall's end.
    fn rig_wake_at(&self, now: Duration) -> Duration {
        let mut at = self.rig.next_wake(now).at;
        for s in &self.rig_stalls {
            let (start, end) = (Duration::from_secs_f64(s.at_s), Duration::from_secs_f64(s.at_s + s.length_s));
            if at >= start && at < end {
                at = end;
            }
        }
        at
    }

    /// The next time something can arrive at the host: a datagram in flight or a rig wake.
    fn next_event(&self, now: Duration) -> Duration {
        let rig = if self.rig.finished() { Duration::MAX } else { self.rig_wake_at(now) };
        let rig = self.attacker.as_ref().and_then(|a| a.next_at()).map_or(rig, |a| a.min(rig));
        lock(&self.net).next_arrival(Side::Host).map_or(rig, |a| a.min(rig))
    }

    /// What the rig sent to addresses other than the host's (the attacker's
    /// and a second host's inboxes).
    pub fn sent_elsewhere(&self) -> Vec<(std::net::SocketAddr, Vec<u8>)> {
        lock(&self.net).elsewhere.clone()
    }
}

/// The host's clock in a simulation: waiting on it runs the world.
pub struct SimClock {
    time: Arc<AtomicU64>,
    pub world: Arc<Mutex<World>>,
}

impl SimClock {
    fn wait_to(&self, target: Duration) {
        let mut w = lock(&self.world);
        let t = w.stalled(target);
        w.advance_to(&self.time, t);
    }

    /// Spends `d` of host time (a computation that takes that long).
    pub fn spend(&self, d: Duration) {
        self.wait_to(self.now() + d);
    }
}

impl Clock for SimClock {
    fn now(&self) -> Duration {
        load(&self.time)
    }

    fn sleep_until(&self, t: Duration) {
        self.wait_to(t.max(self.now()));
    }

    fn sleep(&self, d: Duration) {
        self.wait_to(self.now() + d);
    }

    fn pause(&self, until: Duration) {
        let now = self.now();
        let next = lock(&self.world).next_event(now);
        // At least a microsecond, so that a busy wait always gets on.
        self.wait_to(next.min(until).max(now + Duration::from_micros(1)));
    }

    fn is_virtual(&self) -> bool {
        true
    }
}

/// A started simulation: the host's link (on the virtual clock) and the world.
pub struct Sim {
    pub host_link: Link,
    pub clock: Arc<SimClock>,
}

impl Sim {
    /// Starts the simulation: the rig with its security, the host with
    /// `spec.host_security` (the rig's when not given), the attacker if
    /// the spec has attacks.
    pub fn start(spec: &SimSpec) -> Result<Sim> {
        spec.link.validate()?;
        let rig = RigMachine::new(spec.rig.clone())?;
        let time = Arc::new(AtomicU64::new(0));
        let mut net = Net::new(spec.link.clone());
        net.record_wire = !spec.attacks.is_empty();
        let net = Arc::new(Mutex::new(net));
        let end = |side| Box::new(SimTransport::new(net.clone(), side, time.clone()));
        let view: Arc<dyn Clock> = Arc::new(TimeView(time.clone()));
        let rig_link = Link::secured(end(Side::Rig), view, spec.rig.security.clone(), Role::Rig);
        let mut stalls = spec.stalls.clone();
        stalls.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let mut rig_stalls = spec.rig_stalls.clone();
        rig_stalls.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let attacker = match (spec.attacks.is_empty(), spec.rig.security.key()) {
            (false, Some(k)) => Some(Attacker::new(&spec.attacks, k.clone(), spec.rig.seed)),
            (false, None) => Some(Attacker::new(&spec.attacks, crate::link::key::Key::for_simulation(0), spec.rig.seed)),
            (true, _) => None,
        };
        let world = World { rig, rig_link, net: net.clone(), stalls, rig_stalls, error: None, stalled_s: 0.0, attacker };
        let clock = Arc::new(SimClock { time: time.clone(), world: Arc::new(Mutex::new(world)) });
        let host_security = spec.host_security.clone().unwrap_or_else(|| spec.rig.security.clone());
        let host_link = Link::secured(end(Side::Host), clock.clone(), host_security, Role::Host);
        Ok(Sim { host_link, clock })
    }

    /// The world, locked (between host waits).
    pub fn world(&self) -> MutexGuard<'_, World> {
        lock(&self.clock.world)
    }

    /// The rig's episodes so far, the running one last.
    pub fn rig_episodes(&self) -> Vec<EpisodeRecord> {
        let w = self.world();
        let mut v = w.rig.episodes.clone();
        v.extend(w.rig.current().cloned());
        v
    }

    /// Lets the rig run on for `seconds` with the host silent (its
    /// watchdog, its end of episode).
    pub fn run_rig_for(&self, seconds: f64) {
        self.clock.spend(Duration::from_secs_f64(seconds));
    }
}
