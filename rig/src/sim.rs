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
//!
//! `sim://?KEY=VALUE&...` ([`SimSpec`]) opens one from a rig address, so
//! `cartpend.RigEnv("sim://?initial=0,0,0.05,0&assist=0.5")` and
//! `cartpend-rig deploy --rig sim://` run in virtual time.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use env_core::{EffectId, InitialState, Scenario};

use crate::clock::Clock;
use crate::transport::{Link, Transport};
use crate::virtual_rig::{Dice, FaultPlan, RigMachine, VirtualRigConfig};
use crate::{Error, Result};

/// Faults of the link itself (on top of the virtual rig's own
/// [`FaultPlan`]), applied to every datagram in either direction.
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
        use crate::check::within;
        within("link_loss", self.loss_probability, 0.0, 1.0, "")?;
        within("link_duplicate", self.duplicate_probability, 0.0, 1.0, "")?;
        within("link_corrupt", self.corrupt_probability, 0.0, 1.0, "")?;
        within("link_delay", self.delay_s, 0.0, 10.0, "s")?;
        within("link_jitter", self.jitter_s, 0.0, 10.0, "s")?;
        if let Some((a, d)) = self.cut {
            within("link_cut_at", a, 0.0, crate::check::MAX_SECONDS, "s")?;
            within("link_cut_s", d, 0.0, crate::check::MAX_SECONDS, "s")?;
        }
        Ok(())
    }
}

/// A stall of the host: its waits that reach `at` return only at `at + length`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stall {
    pub at_s: f64,
    pub length_s: f64,
}

/// Everything a simulated rig is made of.
#[derive(Debug, Clone)]
pub struct SimSpec {
    pub rig: VirtualRigConfig,
    pub link: LinkFaults,
    pub stalls: Vec<Stall>,
}

impl SimSpec {
    /// The report's rig, near upright, no faults.
    pub fn new() -> SimSpec {
        let mut rig = VirtualRigConfig::new(env_core::Profile::report_rig());
        rig.realtime_priority = 0;
        rig.idle_timeout_s = Some(60.0);
        SimSpec { rig, link: LinkFaults::default(), stalls: Vec::new() }
    }
}

impl Default for SimSpec {
    fn default() -> Self {
        SimSpec::new()
    }
}

impl PartialEq for SimSpec {
    fn eq(&self, other: &Self) -> bool {
        format!("{self:?}") == format!("{other:?}")
    }
}

fn num(key: &str, v: &str) -> Result<f64> {
    v.parse::<f64>().map_err(|e| Error::config(format!("{key}={v}"), e.to_string()))
}

fn nums(key: &str, v: &str) -> Result<Vec<f64>> {
    v.split(',').map(|x| num(key, x)).collect()
}

impl std::str::FromStr for SimSpec {
    type Err = Error;
    /// `[?]key=value&...`: `profile`, `on` (an effect, repeatable),
    /// `set=PATH:VALUE`, `initial=x,x_dot,theta,theta_dot`, `seed`,
    /// `encoder_offset`, `assist`, the virtual rig's faults (`loss`, `delay`,
    /// `jitter`, `spike_at`, `spike_rad`, `disconnect_at`, `silence_at`,
    /// `malformed_at`, `lift_at`), the link's (`link_loss`,
    /// `link_duplicate`, `link_corrupt`, `link_delay`, `link_jitter`,
    /// `link_cut=AT,SECONDS`) and host stalls (`stall=AT,SECONDS`, repeatable).
    fn from_str(s: &str) -> Result<SimSpec> {
        let mut spec = SimSpec::new();
        let mut initial = None;
        let f = &mut spec.rig.faults;
        for kv in s.trim_start_matches('?').split('&').filter(|x| !x.is_empty()) {
            let (k, v) = kv.split_once('=').ok_or_else(|| Error::config(kv, "expected KEY=VALUE"))?;
            match k {
                "profile" => spec.rig.profile = crate::deploy::load_profile(v)?,
                "on" => {
                    let id = EffectId::from_name(v).ok_or_else(|| Error::config(format!("on={v}"), "unknown effect"))?;
                    spec.rig.profile.set_on(id, true);
                }
                "set" => {
                    let (path, x) = v.split_once(':').ok_or_else(|| Error::config(format!("set={v}"), "expected PATH:VALUE"))?;
                    spec.rig.profile.set(path, num(k, x)?)?;
                }
                "initial" => initial = Some(nums(k, v)?),
                "seed" => spec.rig.seed = v.parse::<u64>().map_err(|e| Error::config(format!("seed={v}"), e.to_string()))?,
                "encoder_offset" => {
                    spec.rig.encoder_offset_counts =
                        v.parse::<i64>().map_err(|e| Error::config(format!("encoder_offset={v}"), e.to_string()))?
                }
                "assist" => f.assist_after_s = Some(num(k, v)?),
                "loss" => f.loss_probability = num(k, v)?,
                "delay" => f.delay_s = num(k, v)?,
                "jitter" => f.jitter_s = num(k, v)?,
                "spike_at" => f.spike_at_s = Some(num(k, v)?),
                "spike_rad" => f.spike_rad = num(k, v)?,
                "disconnect_at" => f.disconnect_at_s = Some(num(k, v)?),
                "silence_at" => f.silence_at_s = Some(num(k, v)?),
                "malformed_at" => f.malformed_at_s = Some(num(k, v)?),
                "lift_at" => f.lift_at_s = Some(num(k, v)?),
                "link_loss" => spec.link.loss_probability = num(k, v)?,
                "link_duplicate" => spec.link.duplicate_probability = num(k, v)?,
                "link_corrupt" => spec.link.corrupt_probability = num(k, v)?,
                "link_delay" => spec.link.delay_s = num(k, v)?,
                "link_jitter" => spec.link.jitter_s = num(k, v)?,
                "link_cut" | "stall" => {
                    let p = nums(k, v)?;
                    let [a, d] = p[..] else { return Err(Error::config(format!("{k}={v}"), "expected AT,SECONDS")) };
                    if k == "stall" {
                        crate::check::within("stall at", a, 0.0, crate::check::MAX_SECONDS, "s")?;
                        crate::check::within("stall length", d, 0.0, 60.0, "s")?;
                        spec.stalls.push(Stall { at_s: a, length_s: d });
                    } else {
                        spec.link.cut = Some((a, d));
                    }
                }
                _ => return Err(Error::config(k, "unknown key of a sim:// rig")),
            }
        }
        if let Some(s) = initial {
            let [x, xd, th, thd] = s[..] else { return Err(Error::config("initial", format!("expected 4 values, got {}", s.len()))) };
            spec.rig.scenario = Scenario { initial: InitialState::fixed([x, xd, th, thd]), kicks: vec![] };
        }
        spec.rig.faults.seed = spec.rig.seed;
        spec.link.seed = spec.rig.seed ^ 0x5eed;
        Ok(spec)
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
struct Net {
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
    fn send(&mut self, from: Side, bytes: &[u8], now: Duration) {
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
    fn recv(&mut self, to: Side, now: Duration, buf: &mut [u8]) -> usize {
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

    fn next_arrival(&self, to: Side) -> Option<Duration> {
        self.queues[queue_of(to)].iter().map(|p| p.at).min()
    }
}

/// One end of the in-memory link.
pub struct SimTransport {
    net: Arc<Mutex<Net>>,
    side: Side,
    time: Arc<AtomicU64>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

fn load(time: &AtomicU64) -> Duration {
    Duration::from_nanos(time.load(Ordering::Relaxed))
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

/// The rig, its end of the link and the host's stall schedule.
pub struct World {
    pub rig: RigMachine,
    rig_link: Link,
    net: Arc<Mutex<Net>>,
    stalls: Vec<Stall>,
    /// The rig machine's first error (it then stops).
    pub error: Option<Error>,
    /// Sum of the host stalls taken, s.
    pub stalled_s: f64,
}

impl World {
    /// Runs the rig and the link up to `target`.
    fn advance_to(&mut self, time: &AtomicU64, target: Duration) {
        loop {
            let now = load(time);
            if self.rig.finished() || self.error.is_some() {
                break;
            }
            let w = self.rig.next_wake(now);
            if w.at > target {
                break;
            }
            let at = w.at.max(now);
            time.store(at.as_nanos() as u64, Ordering::Relaxed);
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

    /// The next time something can arrive at the host: a datagram in flight or a rig wake.
    fn next_event(&self, now: Duration) -> Duration {
        let rig = if self.rig.finished() { Duration::MAX } else { self.rig.next_wake(now).at };
        lock(&self.net).next_arrival(Side::Host).map_or(rig, |a| a.min(rig))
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
    pub fn start(spec: &SimSpec) -> Result<Sim> {
        spec.link.validate()?;
        let rig = RigMachine::new(spec.rig.clone())?;
        let time = Arc::new(AtomicU64::new(0));
        let net = Arc::new(Mutex::new(Net {
            faults: spec.link.clone(),
            dice: Dice(spec.link.seed),
            queues: [Vec::new(), Vec::new()],
            order: 0,
            dropped: 0,
        }));
        let end = |side| Box::new(SimTransport { net: net.clone(), side, time: time.clone() });
        let rig_link = Link::with_clock(end(Side::Rig), Arc::new(TimeView(time.clone())));
        let mut stalls = spec.stalls.clone();
        stalls.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        let world = World { rig, rig_link, net: net.clone(), stalls, error: None, stalled_s: 0.0 };
        let clock = Arc::new(SimClock { time: time.clone(), world: Arc::new(Mutex::new(world)) });
        let host_link = Link::with_clock(end(Side::Host), clock.clone());
        Ok(Sim { host_link, clock })
    }

    /// The world, locked (between host waits).
    pub fn world(&self) -> MutexGuard<'_, World> {
        lock(&self.clock.world)
    }

    /// The rig's episodes so far, the running one last.
    pub fn rig_episodes(&self) -> Vec<crate::virtual_rig::EpisodeRecord> {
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

/// The faults the virtual rig itself injects, for a spec built in code.
pub fn with_faults(mut spec: SimSpec, faults: FaultPlan) -> SimSpec {
    spec.rig.faults = faults;
    spec
}
