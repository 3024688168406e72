//! A rig run driven one step at a time from outside: what `cartpend.RigEnv`
//! (a gymnasium env over the rig) is built on.
//!
//! The 200 Hz loop still runs in Rust on its own thread ([`host::run`], with
//! every safety stop, the timing figures and the crash-safe log); the caller
//! only answers each cycle's observation with a command. The loop waits for
//! that answer at most `action_timeout_s`; a late answer is dropped, the
//! previous command is held (zero-order hold, as in a stale cycle) and the
//! cycle counts against the loop's deadline, so a caller that stops calling
//! `step` is stopped by the loop's miss limit, and the rig's own watchdog
//! zeroes the motor three periods after the commands stop.
//!
//! Episodes: every [`Session::start_episode`] first brings the rig to a
//! start (the start-up sequence of [`crate::startup`]: the full one on the
//! first episode if asked, then a quick reset that keeps the calibration),
//! and then runs the loop, with one log file per episode.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use env_core::Model;

use crate::convert::Calibration;
use crate::host::{self, HostConfig, RunReport};
use crate::log::LogWriter;
use crate::policy::Policy;
use crate::clock::Clock;
use crate::startup::{self, Stage, StartupConfig};
use crate::transport::{Link, RigAddress};
use crate::{Error, Result};

/// How long [`Session::next_event`] spins before it blocks.
const SPIN_FOR_EVENT: Duration = Duration::from_millis(6);

/// How an episode's start is prepared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartupMode {
    /// The whole start-up sequence on the first episode (sensor and sign
    /// checks, centring, rest, re-zero), quick resets afterwards.
    Full,
    /// Quick resets only (centre, then in range or at rest), starting from
    /// the configured calibration: for a rig already checked and zeroed.
    Quick,
    /// No start-up at all: the loop starts on the first frame (the
    /// pendulum must already be within the operating range).
    None,
}

impl std::str::FromStr for StartupMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "full" => Ok(StartupMode::Full),
            "quick" => Ok(StartupMode::Quick),
            "none" => Ok(StartupMode::None),
            _ => Err(Error::config("startup", format!("must be \"full\", \"quick\" or \"none\", got {s:?}"))),
        }
    }
}

/// What a session needs besides the rig's model.
#[derive(Debug, Clone)]
pub struct SessionOptions {
    /// `udp://HOST:PORT` or `serial:///dev/ttyACM0[?baud=N]`.
    pub rig: String,
    /// Name written into the logs (the profile the raw scales come from).
    pub profile_name: String,
    /// The policy's name, for the logs.
    pub policy_name: String,
    /// Episode length, s: the run ends `Completed` after this long.
    pub episode_s: f64,
    /// The run stops when |theta| passes this, rad (`f64::INFINITY`: never).
    pub range_rad: f64,
    /// Balancing: at a reset, wait until |theta| is within this (a person
    /// brings the pendulum up). `None` (swing-up): wait until it hangs at rest.
    pub in_range_rad: Option<f64>,
    pub startup: StartupMode,
    /// Longest wait for the caller's command in each cycle, s.
    pub action_timeout_s: f64,
    /// Episode logs go here as `episode-NNNN.log`.
    pub log_dir: PathBuf,
    pub host: HostConfig,
    pub startup_config: StartupConfig,
}

impl SessionOptions {
    pub fn new(rig: &str, episode_s: f64, log_dir: PathBuf) -> Self {
        let mut host = HostConfig::new(episode_s);
        host.status_interval_s = 0.0;
        SessionOptions {
            rig: rig.to_string(),
            profile_name: "report-rig".into(),
            policy_name: "external (rig session)".into(),
            episode_s,
            range_rad: crate::policy::LQR_RANGE_RAD,
            in_range_rad: Some(0.1),
            startup: StartupMode::Full,
            action_timeout_s: 0.002,
            log_dir,
            host,
            startup_config: StartupConfig::default(),
        }
    }
}

/// One observation the caller must answer, or the end of the episode.
#[derive(Debug, Clone)]
pub enum Event {
    /// A start-up stage began.
    Stage(Stage),
    /// A cycle's observation `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`
    /// at run time `t_s`; answer with [`Session::act`].
    Observation { obs: [f64; 4], cycle: u64, t_s: f64, previous_late: bool },
    /// The run ended (its reason says why; every reason but `Completed` is
    /// a safety stop), with its log.
    Ended { report: Box<RunReport>, log_path: PathBuf, log_records: u64 },
    /// The episode could not start: the start-up failed or the rig is
    /// unreachable. The error as text: an event is `Clone`, and the
    /// [`Error`] it came from may hold an I/O error, which is not.
    Failed(String),
}

/// The caller's answer to one cycle: the command, and (virtual time only)
/// how long the caller took, s; `None` when the caller went on without
/// answering (it called [`Session::next_event`] instead of [`Session::act`]).
type Answer = (u64, Option<f64>, f64);

/// The loop's policy: hands each observation to the caller, waits for its answer.
struct ChannelPolicy {
    events: Sender<Event>,
    actions: Receiver<Answer>,
    /// The loop's clock: on a virtual one the wait for the caller takes no
    /// time of its own, only the time the caller says it took.
    clock: Arc<dyn Clock>,
    stop: Arc<AtomicBool>,
    cycle: u64,
    held: f64,
    late: bool,
    timeout: Duration,
    range_rad: f64,
    name: String,
}

impl Policy for ChannelPolicy {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        self.act_at(obs, f64::NAN)
    }

    fn act_at(&mut self, obs: &[f64; 4], t_s: f64) -> f64 {
        let cycle = self.cycle;
        self.cycle += 1;
        let ev = Event::Observation { obs: *obs, cycle, t_s, previous_late: self.late };
        if self.events.send(ev).is_err() {
            // Nobody is listening any more: end the run safely.
            self.stop.store(true, Ordering::Relaxed);
            return 0.0;
        }
        if self.clock.is_virtual() {
            return self.wait_virtual(cycle);
        }
        // Spin rather than block: a blocked thread's wake-up costs this VM
        // hundreds of us, and the wait is within the loop's own deadline.
        let deadline = Instant::now() + self.timeout;
        loop {
            match self.actions.try_recv() {
                Ok((k, Some(u), _)) if k == cycle => {
                    self.late = false;
                    self.held = u;
                    return u;
                }
                Ok((k, None, _)) if k == cycle => {
                    // The caller went on without answering: it will not come.
                    self.late = true;
                    return self.held;
                }
                // An answer to an earlier cycle that came too late: dropped.
                Ok(_) => continue,
                Err(TryRecvError::Empty) if Instant::now() < deadline => std::hint::spin_loop(),
                Err(TryRecvError::Empty) => {
                    self.late = true;
                    return self.held;
                }
                Err(TryRecvError::Disconnected) => {
                    self.stop.store(true, Ordering::Relaxed);
                    return 0.0;
                }
            }
        }
    }

    fn answer_was_late(&self) -> bool {
        self.late
    }

    fn reset(&mut self) {
        self.cycle = 0;
        self.held = 0.0;
        self.late = false;
    }

    fn name(&self) -> String {
        self.name.clone()
    }

    fn operating_range_rad(&self) -> f64 {
        self.range_rad
    }
}

impl ChannelPolicy {
    /// In virtual time: waits (in real time, as long as it takes) for the
    /// caller's answer, then spends the time the caller took; an answer
    /// that took longer than the timeout is late, as in real time.
    fn wait_virtual(&mut self, cycle: u64) -> f64 {
        let timeout_s = self.timeout.as_secs_f64();
        loop {
            match self.actions.recv() {
                Ok((k, _, _)) if k != cycle => continue,
                Ok((_, Some(u), took_s)) if took_s <= timeout_s => {
                    self.clock.sleep(Duration::from_secs_f64(took_s.max(0.0)));
                    self.late = false;
                    self.held = u;
                    return u;
                }
                Ok(_) => {
                    self.clock.sleep(self.timeout);
                    self.late = true;
                    return self.held;
                }
                Err(_) => {
                    self.stop.store(true, Ordering::Relaxed);
                    return 0.0;
                }
            }
        }
    }
}

struct Running {
    thread: JoinHandle<(Option<Link>, Option<Calibration>)>,
    events: Receiver<Event>,
    actions: Sender<Answer>,
    stop: Arc<AtomicBool>,
}

/// A connection to a rig, run episode by episode, step by step.
pub struct Session {
    opts: SessionOptions,
    model: Model,
    address: RigAddress,
    link: Option<Link>,
    /// Set by the first successful start-up (or from the options).
    calibration: Option<Calibration>,
    episodes: u32,
    running: Option<Running>,
    /// The cycle awaiting an answer.
    pending: Option<u64>,
}

impl Session {
    /// Checks the options and opens the link (no frame is sent yet).
    pub fn open(model: Model, opts: SessionOptions) -> Result<Session> {
        if !(opts.episode_s.is_finite() && opts.episode_s > 0.0) {
            return Err(Error::config("episode_s", format!("must be a time > 0 s, got {}", opts.episode_s)));
        }
        if opts.range_rad.is_nan() || opts.range_rad <= 0.0 {
            return Err(Error::config("range_rad", format!("must be > 0 rad (inf: no limit), got {}", opts.range_rad)));
        }
        if !(opts.action_timeout_s.is_finite() && opts.action_timeout_s > 0.0 && opts.action_timeout_s < model.period_s) {
            return Err(Error::config(
                "action_timeout_s",
                format!("must be in (0, {}) s (less than a period), got {}", model.period_s, opts.action_timeout_s),
            ));
        }
        if let Some(r) = opts.in_range_rad {
            if !(r.is_finite() && r > 0.0 && r <= opts.range_rad) {
                return Err(Error::config("in_range_rad", format!("must be in (0, {}] rad (the operating range), got {r}", opts.range_rad)));
            }
        }
        let mut host = opts.host.clone();
        host.seconds = opts.episode_s;
        host.validate(&model)?;
        std::fs::create_dir_all(&opts.log_dir).map_err(|e| Error::io(format!("log_dir {}", opts.log_dir.display()), e))?;
        let address: RigAddress = opts.rig.parse()?;
        let link = address.connect().map_err(|e| Error::Link(format!("cannot open the rig at {}: {e}", opts.rig)))?;
        let calibration = match opts.startup {
            StartupMode::Full => None,
            _ => Some(Calibration {
                encoder_zero_counts: opts.startup_config.encoder_zero_counts,
                angle_offset_rad: opts.startup_config.angle_offset_rad,
            }),
        };
        Ok(Session { opts, model, address, link: Some(link), calibration, episodes: 0, running: None, pending: None })
    }

    pub fn options(&self) -> &SessionOptions {
        &self.opts
    }

    /// The calibration in use (after the first start-up).
    pub fn calibration(&self) -> Option<Calibration> {
        self.calibration
    }

    /// Ends the running episode, if any, and starts the next: start-up,
    /// then the loop. Wait for its first [`Event::Observation`] with [`Session::next_event`].
    pub fn start_episode(&mut self) -> Result<()> {
        self.end_episode();
        let link = match self.link.take() {
            Some(l) => l,
            // Lost with a failed run: open it again.
            None => self.address.connect().map_err(|e| Error::Link(format!("cannot open the rig at {}: {e}", self.opts.rig)))?,
        };
        self.episodes += 1;
        let (ev_tx, ev_rx) = mpsc::channel();
        let (act_tx, act_rx) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let startup = self.startup_config_for_this_episode();
        let mut cfg = self.opts.host.clone();
        cfg.seconds = self.opts.episode_s;
        if let Some(c) = self.calibration {
            cfg.calibration = c;
        }
        let policy = ChannelPolicy {
            events: ev_tx.clone(),
            actions: act_rx,
            clock: link.clock(),
            stop: stop.clone(),
            cycle: 0,
            held: 0.0,
            late: false,
            timeout: Duration::from_secs_f64(self.opts.action_timeout_s),
            range_rad: self.opts.range_rad,
            name: self.opts.policy_name.clone(),
        };
        let log_path = self.opts.log_dir.join(format!("episode-{:04}.log", self.episodes));
        let job = EpisodeJob {
            model: self.model,
            rig: self.opts.rig.clone(),
            profile_name: self.opts.profile_name.clone(),
            cfg,
            startup,
            log_path,
            stop: stop.clone(),
            events: ev_tx,
        };
        let thread = std::thread::Builder::new()
            .name("rig-session".into())
            .spawn(move || job.run(link, policy))
            .map_err(|e| Error::System(e.to_string()))?;
        self.running = Some(Running { thread, events: ev_rx, actions: act_tx, stop });
        self.pending = None;
        Ok(())
    }

    fn startup_config_for_this_episode(&self) -> Option<StartupConfig> {
        let mut s = self.opts.startup_config.clone();
        s.in_range_rad = self.opts.in_range_rad;
        match (self.opts.startup, self.calibration) {
            (StartupMode::None, _) if self.episodes == 1 => None,
            (_, None) => Some(StartupConfig { quick: false, ..s }),
            (_, Some(c)) => Some(StartupConfig {
                quick: true,
                encoder_zero_counts: c.encoder_zero_counts,
                angle_offset_rad: c.angle_offset_rad,
                ..s
            }),
        }
    }

    /// Answers the pending observation with `command` (A or V; the loop
    /// clamps it to the amplifier's limit). A non-finite command is an
    /// [`Error::Config`]; with none pending, an [`Error::Session`].
    pub fn act(&mut self, command: f64) -> Result<()> {
        self.act_after(command, 0.0)
    }

    /// [`Session::act`], for a caller that took `took_s` to answer. On a
    /// virtual clock (`sim://`) the loop spends that time waiting (an answer
    /// later than `action_timeout_s` is late); in real time the time it took
    /// is real and `took_s` is ignored.
    pub fn act_after(&mut self, command: f64, took_s: f64) -> Result<()> {
        if !command.is_finite() {
            return Err(Error::config("command", format!("must be finite, got {command}")));
        }
        let (Some(r), Some(cycle)) = (&self.running, self.pending.take()) else {
            return Err(Error::Session(
                "no observation is waiting for a command: call reset() first (the episode may have ended)".into(),
            ));
        };
        // A closed channel means the loop already ended; its Ended event follows.
        let _ = r.actions.send((cycle, Some(command), took_s));
        Ok(())
    }

    /// The next event of the running episode, waiting at most `timeout`
    /// (`None` when nothing came). After `Ended` or `Failed` the episode is over.
    pub fn next_event(&mut self, timeout: Duration) -> Result<Option<Event>> {
        let Some(r) = &self.running else {
            return Err(Error::Session("no episode is running: call reset() first".into()));
        };
        if let Some(cycle) = self.pending.take() {
            // Going on without answering: the loop holds its command (late).
            let _ = r.actions.send((cycle, None, 0.0));
        }
        // Spin briefly first: the next observation is normally due within a
        // period, and a blocked thread wakes late on a loaded machine.
        let spin_until = Instant::now() + timeout.min(SPIN_FOR_EVENT);
        let mut got = r.events.try_recv().map_err(|_| RecvTimeoutError::Timeout);
        while matches!(got, Err(RecvTimeoutError::Timeout)) && Instant::now() < spin_until {
            std::hint::spin_loop();
            got = r.events.try_recv().map_err(|e| match e {
                TryRecvError::Empty => RecvTimeoutError::Timeout,
                TryRecvError::Disconnected => RecvTimeoutError::Disconnected,
            });
        }
        if matches!(got, Err(RecvTimeoutError::Timeout)) {
            got = r.events.recv_timeout(timeout.saturating_sub(timeout.min(SPIN_FOR_EVENT)));
        }
        match got {
            Ok(ev) => {
                match &ev {
                    Event::Observation { cycle, .. } => self.pending = Some(*cycle),
                    Event::Ended { .. } | Event::Failed(_) => self.join(),
                    Event::Stage(_) => {}
                }
                Ok(Some(ev))
            }
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => {
                self.join();
                Err(Error::System("the rig session's thread ended without a word (it panicked?)".into()))
            }
        }
    }

    /// Asks the running episode to stop safely (Ctrl-C): the loop zeroes the
    /// command in its next cycle; its `Ended` event follows.
    pub fn interrupt(&self) {
        if let Some(r) = &self.running {
            r.stop.store(true, Ordering::Relaxed);
        }
    }

    pub fn is_running(&self) -> bool {
        self.running.is_some()
    }

    /// Stops the running episode (if any) and waits for its thread.
    pub fn end_episode(&mut self) {
        if let Some(r) = &self.running {
            r.stop.store(true, Ordering::Relaxed);
            self.join();
        }
    }

    fn join(&mut self) {
        if let Some(r) = self.running.take() {
            drop(r.actions);
            if let Ok((link, cal)) = r.thread.join() {
                self.link = link;
                if cal.is_some() {
                    self.calibration = cal;
                }
            }
        }
        self.pending = None;
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        self.end_episode();
    }
}

/// What the episode thread does: start-up, then the loop with its log.
struct EpisodeJob {
    model: Model,
    rig: String,
    profile_name: String,
    cfg: HostConfig,
    startup: Option<StartupConfig>,
    log_path: PathBuf,
    stop: Arc<AtomicBool>,
    events: Sender<Event>,
}

impl EpisodeJob {
    /// Returns the link (unless it failed) and the calibration the start-up found.
    fn run(mut self, mut link: Link, mut policy: ChannelPolicy) -> (Option<Link>, Option<Calibration>) {
        let mut found = None;
        if let Some(scfg) = self.startup.take() {
            let events = self.events.clone();
            match startup::run(&mut link, &self.model, scfg, &self.stop, &mut |st| {
                let _ = events.send(Event::Stage(st));
            }) {
                Ok(cal) => {
                    self.cfg.calibration = cal;
                    found = Some(cal);
                }
                Err(e) => {
                    let _ = self.events.send(Event::Failed(e.to_string()));
                    return (Some(link), found);
                }
            }
        }
        let meta = host::run_meta(&self.model, &policy, &self.rig, &self.profile_name, &self.cfg);
        let mut log = match LogWriter::create(&self.log_path, &meta) {
            Ok(l) => l,
            Err(e) => {
                let _ = self.events.send(Event::Failed(format!("cannot create log {}: {e}", self.log_path.display())));
                return (Some(link), found);
            }
        };
        let result = host::run(&mut link, &self.model, &mut policy, &self.cfg, Some(&mut log), &self.stop, &mut |_| {});
        let written = log.finish();
        let ev = match (result, written) {
            (Ok(report), Ok(n)) => Event::Ended { report: Box::new(report), log_path: self.log_path.clone(), log_records: n },
            (Err(e), _) => Event::Failed(e.to_string()),
            (Ok(_), Err(e)) => Event::Failed(format!("log {}: {e}", self.log_path.display())),
        };
        let _ = self.events.send(ev);
        (Some(link), found)
    }
}
