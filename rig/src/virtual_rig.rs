//! The virtual rig: the env-core simulator served behind the wire protocol,
//! in real time, with the rig-side watchdog and fault injection.
//!
//! It behaves as the rig's I/O bridge is specified to (docs/rig-protocol.md):
//! every period it latches the newest command, samples the sensors and sends
//! one sensor frame. The simulator's step stands for the period that just
//! ended, so the profile's one-sample command delay is the latch: a command
//! answering frame k is latched at tick k+1 and drives the motor until k+2.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use env_core::{Batch, Model, Profile, Scenario};

use crate::clock::RealClock;
use crate::convert::AmpCoding;
use crate::protocol::{self, status, FaultCode, Frame, Message, SensorFrame};
use crate::transport::{Link, Transport};
use crate::{Error, Result};

/// A link that failed under the rig: the episode cannot go on.
fn link_err(e: std::io::Error) -> Error {
    Error::Link(e.to_string())
}

/// Faults the virtual rig injects on purpose. Times are seconds since the
/// episode started (the host's first heartbeat).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    /// Probability of dropping each outgoing sensor frame and each incoming command.
    pub loss_probability: f64,
    /// Extra delay of every outgoing sensor frame, s.
    pub delay_s: f64,
    /// Uniform random extra delay in [0, jitter_s] on top, s.
    pub jitter_s: f64,
    /// Add `spike_rad` to the angle reading of the one sample at this time.
    pub spike_at_s: Option<f64>,
    pub spike_rad: f64,
    /// From this time on the link is gone: nothing is sent or read (the
    /// simulation runs on, and the watchdog zeroes the motor).
    pub disconnect_at_s: Option<f64>,
    /// From this time on no sensor frames are sent; commands are still read.
    pub silence_at_s: Option<f64>,
    /// From this time on every outgoing frame is damaged (one byte flipped).
    pub malformed_at_s: Option<f64>,
    /// At this time the pendulum is put upright at rest (a person lifting it
    /// into the policy's range, for the start-up sequence).
    pub lift_at_s: Option<f64>,
    /// A helper at the rig between runs: whenever the motor has been
    /// disabled for this long with the pendulum not upright, it is put
    /// upright at rest (as a person does before the next balancing
    /// episode); a cart stranded beyond the soft limit for
    /// [`ASSIST_PUSH_AFTER_S`] is pushed back 5 cm inside it (homing and
    /// centring need that on a rig whose switch cuts the motor). Keep it
    /// longer than a full start-up's rest and re-zero, which need the
    /// pendulum hanging: four swing periods, about 6 s on the report's rig,
    /// plus the time a swing takes to die down.
    pub assist_after_s: Option<f64>,
    pub seed: u64,
}

#[derive(Debug, Clone)]
pub struct VirtualRigConfig {
    pub profile: Profile,
    pub scenario: Scenario,
    pub seed: u64,
    /// The episode ends (and the rig waits for a new host) after this long.
    pub max_episode_s: f64,
    /// Periods without a command before the watchdog zeroes the output.
    pub watchdog_periods: u64,
    /// Encoder count at the track centre (a real encoder counts from wherever it powered up).
    pub encoder_offset_counts: i64,
    pub faults: FaultPlan,
    /// Episodes to serve before returning (None: until stopped).
    pub max_episodes: Option<u32>,
    /// Give up waiting for a host after this long (None: wait forever).
    pub idle_timeout_s: Option<f64>,
    /// SCHED_FIFO priority of the rig thread (0: normal scheduling).
    pub realtime_priority: i32,
}

impl VirtualRigConfig {
    pub fn new(profile: Profile) -> Self {
        VirtualRigConfig {
            profile,
            scenario: Scenario::default(),
            seed: 0,
            max_episode_s: 3600.0,
            watchdog_periods: 3,
            encoder_offset_counts: 0,
            faults: FaultPlan::default(),
            max_episodes: None,
            idle_timeout_s: None,
            realtime_priority: 70,
        }
    }
}

/// What happened on the rig side of one episode, with the true states.
#[derive(Debug, Clone, Default)]
pub struct EpisodeRecord {
    pub ticks: u64,
    pub commands_received: u64,
    pub bad_frames_received: u64,
    /// Ticks at which the watchdog held the output at zero.
    pub watchdog_ticks: u64,
    /// Times this machine stalled for more than a period (simulated time paused).
    pub stalls: u64,
    /// True state `[x, x_dot, theta, theta_dot]` at every tick.
    pub true_state: Vec<[f64; 4]>,
    /// The command handed to the simulator at every tick (0 when cut).
    pub latched_command: Vec<f64>,
    /// Sequence number of the command frame latched at every tick (0: none).
    pub latched_seq: Vec<u32>,
    /// Ticks at which a person's hands set the state (the lift, the
    /// assistant), with the state they set: with the latched commands, what
    /// replays the episode exactly.
    pub hands: Vec<(u64, [f64; 4])>,
}

/// A tiny deterministic generator for fault injection (splitmix64).
pub struct Dice(pub u64);

impl Dice {
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl FaultPlan {
    /// Refuses probabilities outside [0, 1] and non-finite or negative
    /// times, naming the option (a NaN time never comes, a NaN spike is no spike).
    pub fn validate(&self) -> Result<()> {
        use crate::check::{above, time_opt, within, MAX_SECONDS};
        within("loss (loss_probability)", self.loss_probability, 0.0, 1.0, "")?;
        within("delay (delay_s)", self.delay_s, 0.0, 10.0, "s")?;
        within("jitter (jitter_s)", self.jitter_s, 0.0, 10.0, "s")?;
        time_opt("spike_at (spike_at_s)", self.spike_at_s, MAX_SECONDS)?;
        within("spike_rad", self.spike_rad, -10.0, 10.0, "rad")?;
        time_opt("disconnect_at (disconnect_at_s)", self.disconnect_at_s, MAX_SECONDS)?;
        time_opt("silence_at (silence_at_s)", self.silence_at_s, MAX_SECONDS)?;
        time_opt("malformed_at (malformed_at_s)", self.malformed_at_s, MAX_SECONDS)?;
        time_opt("lift_at (lift_at_s)", self.lift_at_s, MAX_SECONDS)?;
        if let Some(a) = self.assist_after_s {
            above("assist (assist_after_s)", a, 0.0, MAX_SECONDS, "s")?;
        }
        Ok(())
    }
}

/// Refuses an initial state off the rail or not finite
/// (`--initial 100,0,0,0` would start the cart 100 m down a 0.77 m rail).
pub fn check_initial(s: [f64; 4], model: &Model) -> Result<()> {
    use crate::check::within;
    let rail = model.rail_half_length_m;
    within("initial x", s[0], -rail, rail, "m (on the rail: rig.rail_half_length_m)")?;
    within("initial x_dot", s[1], -10.0, 10.0, "m/s")?;
    within("initial theta", s[2], -10.0, 10.0, "rad")?;
    within("initial theta_dot", s[3], -100.0, 100.0, "rad/s")?;
    Ok(())
}

impl VirtualRigConfig {
    /// Checks every bound and time of the configuration and compiles the
    /// rig's model; a bad profile or option is refused before anything is
    /// served (or announced).
    pub fn validate(&self) -> Result<Model> {
        use crate::check::above;
        self.faults.validate()?;
        above("max_episode_s", self.max_episode_s, 0.0, crate::check::MAX_SECONDS, "s")?;
        crate::check::count("watchdog_periods", self.watchdog_periods, 1, 1000)?;
        if let Some(t) = self.idle_timeout_s {
            above("idle_timeout (idle_timeout_s)", t, 0.0, crate::check::MAX_SECONDS, "s")?;
        }
        let probe = Batch::new(self.profile.clone(), self.scenario.clone(), 1, self.seed)?;
        let model = probe.slot(0).model;
        check_initial(probe.state(0).to_array(), &model)?;
        if model.amp.command_delay_samples < 1 {
            return Err(Error::Unsupported(
                "the virtual rig needs the profile's `delay` effect with command_delay_samples >= 1: \
                 the rig latches a command at the tick after it arrives"
                    .into(),
            ));
        }
        crate::host::check_model(&model)?;
        crate::convert::RawToObservation::new(&model, Default::default())?;
        Ok(model)
    }
}

/// When the rig machine wants to run next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wake {
    pub at: Duration,
    /// A tick or a release (wait precisely), or an idle poll (sleep coarsely).
    pub precise: bool,
}

/// How often an idle rig looks for a host.
const IDLE_POLL: Duration = Duration::from_micros(500);

/// The virtual rig as a machine driven by time: [`RigMachine::next_wake`]
/// says when it must run, [`RigMachine::wake`] runs it at that time. The
/// real [`serve`] sleeps on the real clock between wakes; the simulation
/// ([`crate::sim`]) runs it from inside the host's clock waits.
pub struct RigMachine {
    config: VirtualRigConfig,
    coding: AmpCoding,
    idle_since: Option<Duration>,
    /// When an idle rig looks for a host next.
    idle_poll_at: Duration,
    episode: Option<Box<Episode>>,
    pub episodes: Vec<EpisodeRecord>,
    finished: bool,
}

impl RigMachine {
    pub fn new(config: VirtualRigConfig) -> Result<RigMachine> {
        let model = config.validate()?;
        let coding = AmpCoding::from_model(&model)?;
        Ok(RigMachine { config, coding, idle_since: None, idle_poll_at: Duration::ZERO, episode: None, episodes: Vec::new(), finished: false })
    }

    /// Served all its episodes, or no host came within the idle timeout.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The episode running now, if any (the harness reads its true state).
    pub fn current(&self) -> Option<&EpisodeRecord> {
        self.episode.as_ref().map(|e| &e.rec)
    }

    pub fn next_wake(&self, now: Duration) -> Wake {
        match &self.episode {
            Some(e) => {
                let tick = e.tick_at();
                let release = e.outbox.iter().map(|(t, _)| *t).min().filter(|r| *r < tick);
                Wake { at: release.unwrap_or(tick), precise: true }
            }
            None => Wake { at: self.idle_poll_at.max(now.saturating_sub(IDLE_POLL)), precise: false },
        }
    }

    /// Runs what is due at `now`: an idle poll, delayed frames, a tick.
    pub fn wake(&mut self, now: Duration, link: &mut Link, stop: bool) -> Result<()> {
        if stop {
            self.end_episode();
            self.finished = true;
            return Ok(());
        }
        match self.episode.as_mut() {
            None => self.idle(now, link),
            Some(e) => {
                e.release_due(now, link);
                if now >= e.tick_at() && e.tick(now, link, &self.coding, &self.config)? {
                    self.end_episode();
                    self.idle_since = Some(now);
                    self.finished = self.config.max_episodes.is_some_and(|m| self.episodes.len() as u32 >= m);
                }
                Ok(())
            }
        }
    }

    fn end_episode(&mut self) {
        if let Some(e) = self.episode.take() {
            self.episodes.push(e.rec);
        }
    }

    /// Waits for a host: any valid frame starts an episode, whose first tick is now.
    fn idle(&mut self, now: Duration, link: &mut Link) -> Result<()> {
        let since = *self.idle_since.get_or_insert(now);
        self.idle_poll_at = now + IDLE_POLL;
        let mut frames = Vec::new();
        link.poll(&mut frames).map_err(link_err)?;
        if frames.is_empty() {
            let timed_out = self.config.idle_timeout_s.is_some_and(|t| (now - since).as_secs_f64() > t);
            if timed_out && self.episodes.is_empty() {
                self.finished = true;
            }
            return Ok(());
        }
        let seed = self.config.seed.wrapping_add(self.episodes.len() as u64);
        let mut e = Box::new(Episode::new(&self.config, seed, now)?);
        if e.tick(now, link, &self.coding, &self.config)? {
            self.episodes.push(e.rec);
        } else {
            self.episode = Some(e);
        }
        Ok(())
    }
}

/// Serves the simulator on `transport` until `stop` is set, the episode
/// limit is reached, or no host came within the idle timeout.
pub fn serve(config: &VirtualRigConfig, transport: Box<dyn Transport>, stop: Arc<AtomicBool>) -> Result<Vec<EpisodeRecord>> {
    let mut machine = RigMachine::new(config.clone())?;
    if config.realtime_priority > 0 {
        if let Err(e) = crate::timing::make_realtime(config.realtime_priority) {
            eprintln!("warning: {e}");
        }
    }
    let clock = RealClock::new();
    let mut link = Link::with_clock(transport, clock.clone());
    while !machine.finished() {
        let w = machine.next_wake(clock.now());
        if w.precise {
            clock.sleep_until(w.at);
        } else {
            clock.sleep(w.at.saturating_sub(clock.now()));
        }
        machine.wake(clock.now(), &mut link, stop.load(Ordering::Relaxed))?;
    }
    Ok(machine.episodes)
}

/// One episode: from the host's first frame until the host has been quiet
/// for a second, the link was cut, or the episode limit.
struct Episode {
    batch: Batch,
    model: Model,
    dice: Dice,
    rec: EpisodeRecord,
    /// Time of tick 0 (moved on when this machine stalls).
    t0: Duration,
    /// The next tick.
    k: u64,
    /// Latched command: (set-point code, enable, command seq).
    latched: (i32, bool, u32),
    last_command_tick: Option<u64>,
    outbox: Vec<(Duration, Vec<u8>)>,
    spiked: bool,
    lifted: bool,
    assist: Assistant,
    frames: Vec<Frame>,
}

impl Episode {
    fn new(config: &VirtualRigConfig, seed: u64, now: Duration) -> Result<Episode> {
        let batch = Batch::new(config.profile.clone(), config.scenario.clone(), 1, seed)?;
        let model = batch.slot(0).model;
        Ok(Episode {
            batch,
            model,
            dice: Dice(config.faults.seed ^ seed),
            rec: EpisodeRecord::default(),
            t0: now,
            k: 0,
            latched: (0, false, 0),
            last_command_tick: None,
            outbox: Vec::new(),
            spiked: false,
            lifted: false,
            assist: Assistant::default(),
            frames: Vec::new(),
        })
    }

    fn period(&self) -> Duration {
        Duration::from_secs_f64(self.model.period_s)
    }

    fn tick_at(&self) -> Duration {
        self.t0 + self.period() * self.k as u32
    }

    /// Sends the delayed frames that are due.
    fn release_due(&mut self, now: Duration, link: &mut Link) {
        let mut i = 0;
        while i < self.outbox.len() {
            if self.outbox[i].0 <= now {
                let (_, b) = self.outbox.remove(i);
                let _ = link.send_raw(&b);
            } else {
                i += 1;
            }
        }
    }

    /// Tick `k`: read the commands, latch, watchdog, step the physics,
    /// sample and send. Returns whether the episode is over.
    fn tick(&mut self, now: Duration, link: &mut Link, coding: &AmpCoding, config: &VirtualRigConfig) -> Result<bool> {
        if now > self.tick_at() + self.period() {
            // This machine stalled for more than a period: let simulated time
            // stand still too, rather than step through the stall in a burst
            // (a virtual rig's physics only runs when it is computed).
            self.t0 = now.saturating_sub(self.period() * self.k as u32);
            self.rec.stalls += 1;
        }
        let k = self.k;
        self.k += 1;
        let now_s = k as f64 * self.model.period_s;
        let f = &config.faults;
        let disconnected = at(f.disconnect_at_s, now_s);
        if !disconnected {
            self.read_commands(k, link, f.loss_probability)?;
        }
        let watchdog = self.watchdog(k, config.watchdog_periods);
        let u = if self.latched.1 { coding.decode(self.latched.0) } else { 0.0 };
        if k > 0 {
            self.batch.step(&[u])?;
        }
        if self.hands(now_s, f)? {
            self.rec.hands.push((k, self.batch.state(0).to_array()));
        }
        let state = self.batch.state(0);
        self.rec.true_state.push(state.to_array());
        self.rec.latched_command.push(u);
        self.rec.latched_seq.push(self.latched.2);
        self.rec.ticks = k + 1;
        let sensor = self.sample(now_s, watchdog, coding, config);
        if !disconnected {
            self.send_sample(k, now, now_s, sensor, link, f)?;
        }
        let quiet_limit = (1.0 / self.model.period_s) as u64;
        let host_quiet = match self.last_command_tick {
            Some(t) => k - t > quiet_limit,
            None => k > 2 * quiet_limit,
        };
        Ok(host_quiet || now_s >= config.max_episode_s)
    }

    /// Everything that came in during the last period; the newest command is latched.
    fn read_commands(&mut self, k: u64, link: &mut Link, loss: f64) -> Result<()> {
        self.frames.clear();
        let bad_before = link.decoder.bad_frames;
        link.poll(&mut self.frames).map_err(link_err)?;
        self.rec.bad_frames_received += link.decoder.bad_frames - bad_before;
        let mut newest: Option<(i32, bool, u32)> = None;
        for fr in &self.frames {
            if let Message::Command(c) = fr.msg {
                if loss > 0.0 && self.dice.next_f64() < loss {
                    continue;
                }
                self.rec.commands_received += 1;
                self.last_command_tick = Some(k);
                // The newest by sequence number, not by arrival: a link that
                // reorders must not let an older enabling command overtake
                // the stop that followed it (found by the simulation harness).
                let against = newest.map_or(self.latched.2, |n| n.2);
                if !is_older(fr.seq, against) {
                    newest = Some((c.set_point_code, c.enable, fr.seq));
                }
            }
        }
        if let Some(c) = newest {
            self.latched = c;
        }
        Ok(())
    }

    /// No command for `periods` periods zeroes the output.
    fn watchdog(&mut self, k: u64, periods: u64) -> bool {
        let watchdog = match self.last_command_tick {
            Some(t) => k - t >= periods,
            None => k >= periods,
        };
        if watchdog {
            self.latched = (0, false, self.latched.2);
            self.rec.watchdog_ticks += 1;
        }
        watchdog
    }

    /// A person's hands: the scheduled lift, and the assistant. Returns
    /// whether they set the state.
    fn hands(&mut self, now_s: f64, f: &FaultPlan) -> Result<bool> {
        let mut moved = false;
        if at(f.lift_at_s, now_s) && !self.lifted {
            self.lifted = true;
            let mut s = self.batch.state(0);
            s.theta_rad = 0.0;
            s.theta_dot_rad_s = 0.0;
            self.batch.set_state(0, s)?;
            moved = true;
        }
        if let Some(after_s) = f.assist_after_s {
            moved |= self.assist.step(&mut self.batch, &self.model, self.latched.1, after_s)?;
        }
        Ok(moved)
    }

    /// The sensor frame of this tick, with the scheduled spike.
    fn sample(&mut self, now_s: f64, watchdog: bool, coding: &AmpCoding, config: &VirtualRigConfig) -> SensorFrame {
        let f = &config.faults;
        let sensors = self.model.sensors;
        let state = self.batch.state(0);
        let obs = self.batch.observation(0);
        let mut adc = sensors.angle_to_adc_code(obs[2]);
        if at(f.spike_at_s, now_s) && !self.spiked {
            self.spiked = true;
            adc += (f.spike_rad / (sensors.adc_lsb_v * sensors.pot_rad_per_v)).round() as i64;
        }
        let soft = !self.model.motor_enabled(state.x_m);
        let mut st = status::SIMULATED;
        if self.latched.1 {
            st |= status::ENABLED;
        }
        if watchdog {
            st |= status::WATCHDOG | status::FAULT;
        }
        if soft {
            st |= status::SOFT_LIMIT;
        }
        if state.x_m.abs() >= self.model.rail_half_length_m {
            st |= status::RAIL_END;
        }
        let fault = if watchdog {
            FaultCode::Watchdog
        } else if soft {
            FaultCode::SoftLimit
        } else {
            FaultCode::None
        };
        SensorFrame {
            encoder_counts: (sensors.position_to_counts(obs[0]) + config.encoder_offset_counts) as i32,
            adc_angle_code: adc as i32,
            amp_readback_code: coding.encode(self.batch.slot(0).applied).0,
            latched_set_point_code: if self.latched.1 { self.latched.0 } else { 0 },
            command_seq: self.latched.2,
            status: st,
            fault,
        }
    }

    /// Sends the sample, or loses, damages or delays it as the plan says.
    fn send_sample(&mut self, k: u64, now: Duration, now_s: f64, sensor: SensorFrame, link: &mut Link, f: &FaultPlan) -> Result<()> {
        let silent = at(f.silence_at_s, now_s);
        let lost = f.loss_probability > 0.0 && self.dice.next_f64() < f.loss_probability;
        if silent || lost {
            return Ok(());
        }
        let frame = Frame { seq: (k + 1) as u32, time_us: (now_s * 1e6).round() as u64, msg: Message::Sensor(sensor) };
        let mut bytes = protocol::encode(&frame).as_slice().to_vec();
        if at(f.malformed_at_s, now_s) {
            let i = (self.dice.next_f64() * bytes.len() as f64) as usize % bytes.len();
            bytes[i] ^= 0x40;
        }
        let extra = f.delay_s + f.jitter_s * self.dice.next_f64();
        if extra > 0.0 {
            self.outbox.push((now + Duration::from_secs_f64(extra), bytes));
            Ok(())
        } else {
            link.send_raw(&bytes).map_err(link_err)
        }
    }
}

/// How far back (in sequence numbers) a command counts as older than the
/// latched one; beyond it a lower number is a new host starting over.
pub const REORDER_WINDOW: u32 = 1000;

/// Whether command `seq` is older than the latched `latched` (wrapping):
/// such a command arrived late, overtaken by a newer one, and is dropped.
pub fn is_older(seq: u32, latched: u32) -> bool {
    let d = latched.wrapping_sub(seq);
    latched != 0 && d != 0 && d <= REORDER_WINDOW
}

/// Whether the scheduled time `t` has come at `now_s`.
fn at(t: Option<f64>, now_s: f64) -> bool {
    t.is_some_and(|t| now_s >= t)
}

/// Where the assistant lets go of the pendulum, rad.
pub const ASSIST_LIFT_RAD: f64 = 0.02;

/// How long a cart stands stranded beyond a switch before the assistant
/// pushes it back, s.
pub const ASSIST_PUSH_AFTER_S: f64 = 1.0;

/// The person at the rig between runs (`FaultPlan::assist_after_s`).
#[derive(Default)]
struct Assistant {
    /// Ticks since the motor was last enabled.
    disabled_ticks: u64,
    /// Ticks the cart has stood beyond the soft limit (the switch cut the motor).
    stranded_ticks: u64,
}

impl Assistant {
    /// One tick of the assistant; returns whether it set the state.
    fn step(&mut self, batch: &mut Batch, model: &env_core::Model, enabled: bool, after_s: f64) -> Result<bool> {
        let after = (after_s / model.period_s).round().max(1.0) as u64;
        let push_after = (ASSIST_PUSH_AFTER_S / model.period_s).round() as u64;
        let s = batch.state(0);
        self.disabled_ticks = if enabled { 0 } else { self.disabled_ticks + 1 };
        let stranded = !model.motor_enabled(s.x_m) && s.x_dot_m_s.abs() < 1e-3;
        self.stranded_ticks = if stranded { self.stranded_ticks + 1 } else { 0 };
        if self.stranded_ticks >= push_after {
            // Push the cart back inside the soft limit by hand: the motor
            // cannot drive it back from beyond the switch.
            let x_m = s.x_m.signum() * (model.soft_limit_m - 0.05).max(0.0);
            batch.set_state(0, env_core::State { x_m, x_dot_m_s: 0.0, ..s })?;
            self.stranded_ticks = 0;
            return Ok(true);
        } else if self.disabled_ticks >= after && s.theta_rad.abs() > 0.05 {
            // Lift the pendulum and let go of it still, a little off upright
            // (no hand finds the unstable equilibrium exactly).
            batch.set_state(0, env_core::State { theta_rad: ASSIST_LIFT_RAD, theta_dot_rad_s: 0.0, ..s })?;
            self.disabled_ticks = 0;
            return Ok(true);
        }
        Ok(false)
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

/// Starts [`serve`] on a fresh loopback UDP port, on its own thread.
pub fn spawn_loopback(config: VirtualRigConfig) -> std::io::Result<Loopback> {
    let server = crate::transport::UdpTransport::bind(([127, 0, 0, 1], 0).into())?;
    let addr = server.local_addr();
    let stop = Arc::new(AtomicBool::new(false));
    let thread = spawn(config, Box::new(server), stop.clone());
    Ok(Loopback { addr, stop, thread })
}

/// Starts [`serve`] on its own thread.
pub fn spawn(
    config: VirtualRigConfig,
    transport: Box<dyn Transport>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<Result<Vec<EpisodeRecord>>> {
    std::thread::Builder::new()
        .name("virtual-rig".into())
        .spawn(move || serve(&config, transport, stop))
        .expect("spawn virtual-rig thread")
}
