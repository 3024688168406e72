//! A rig run driven one step at a time from outside: what `cartpend.RigEnv`
//! (a gymnasium env over the rig) is built on.
//!
//! The 200 Hz loop still runs in Rust on its own thread (`run_loop`, with
//! every safety stop, the timing figures and the crash-safe log); the caller
//! only answers each cycle's observation with a command. The loop waits for
//! that answer at most `action_timeout_s`; a late answer is dropped, the
//! previous command is held (zero-order hold, as in a stale cycle) and the
//! cycle counts against the loop's deadline, so a caller that stops calling
//! `step` is stopped by the loop's miss limit, and the rig's own watchdog
//! zeroes the motor three periods after the commands stop.
//!
//! Episodes: every [`Session::start_episode`] first brings the rig to a
//! start (the start-up sequence: the full one on the first episode if
//! asked, then a quick reset that keeps the calibration), and then runs the
//! loop, with one log file per episode: [`crate::episode`]'s sequence, as a
//! deployment runs it. The logs are `episode-NNNN.log` in `log_dir`, each
//! numbered after the last one there and claimed ([`LogClaim`]), so that a
//! new session, or one beside it on the same directory, never writes over
//! another's log.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use env_core::Model;

use crate::address::RigAddress;
use crate::convert::Calibration;
use crate::episode::{run_episode, EpisodePlan, Progress};
use crate::error::{Error, Result};
use crate::link::framed::Link;
use crate::log::claim::LogClaim;
use crate::session::channel::{Answer, ChannelPolicy, Event};
use crate::session::options::{SessionOptions, StartupMode};
use crate::startup::config::StartupConfig;

/// How long [`Session::next_event`] spins before it blocks.
const SPIN_FOR_EVENT: Duration = Duration::from_millis(6);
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
    /// How the link is secured, for people.
    security: String,
}

impl Session {
    /// Opens the link, keeping a bad key option a [`Error::Config`].
    fn connect(address: &RigAddress, opts: &SessionOptions) -> Result<(Link, String)> {
        address.connect(opts.key.as_deref(), opts.unsigned).map_err(|e| match e {
            Error::Link(m) => Error::Link(format!("cannot open the rig at {}: {m}", opts.rig)),
            e => e,
        })
    }

    /// How the link is secured (`link: signed (...)`), for people.
    pub fn security(&self) -> &str {
        &self.security
    }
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
        let (link, security) = Session::connect(&address, &opts)?;
        let calibration = match opts.startup {
            StartupMode::Full => None,
            _ => Some(Calibration {
                encoder_zero_counts: opts.startup_config.encoder_zero_counts,
                angle_offset_rad: opts.startup_config.angle_offset_rad,
            }),
        };
        Ok(Session { opts, model, address, link: Some(link), calibration, episodes: 0, running: None, pending: None, security })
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
            None => Session::connect(&self.address, &self.opts)?.0,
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
        let timeout = Duration::from_secs_f64(self.opts.action_timeout_s);
        let policy = ChannelPolicy::new(ev_tx.clone(), act_rx, link.clock(), stop.clone(), timeout, self.opts.range_rad, self.opts.policy_name.clone());
        let (log_path, claim) = match claim_next_log(&self.opts.log_dir) {
            Ok(c) => c,
            Err(e) => {
                self.link = Some(link);
                return Err(e);
            }
        };
        let plan = EpisodePlan { model: self.model, rig: self.opts.rig.clone(), profile_name: self.opts.profile_name.clone(), cfg, startup, log_path, log_claim: Some(claim) };
        let job = EpisodeJob { plan, stop: stop.clone(), events: ev_tx };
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
                let ev = newest_event(ev, &r.events);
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

/// What the episode thread does: the episode's sequence, its progress and
/// its end as events.
struct EpisodeJob {
    plan: EpisodePlan,
    stop: Arc<AtomicBool>,
    events: Sender<Event>,
}

impl EpisodeJob {
    /// Returns the link and the calibration the start-up found.
    fn run(self, mut link: Link, mut policy: ChannelPolicy) -> (Option<Link>, Option<Calibration>) {
        let events = self.events.clone();
        let outcome = run_episode(&mut link, &self.plan, &mut policy, &self.stop, &mut |p| {
            if let Progress::Stage { stage, .. } = p {
                let _ = events.send(Event::Stage(stage));
            }
        });
        let ev = match outcome.result {
            Ok(run) => Event::Ended { report: Box::new(run.report), log_path: self.plan.log_path.clone(), log_records: run.log_records },
            Err(e) => Event::Failed(e.to_string()),
        };
        let _ = self.events.send(ev);
        (Some(link), outcome.calibration)
    }
}

/// The next episode log in `dir`, claimed: `episode-NNNN.log` numbered
/// after the highest one there, skipping names another writer holds or
/// that appeared meanwhile (every new session used to start at
/// `episode-0001.log` again, over the last session's log).
fn claim_next_log(dir: &Path) -> Result<(PathBuf, Arc<LogClaim>)> {
    let mut n = highest_episode_log(dir)?;
    loop {
        n = n.checked_add(1).ok_or_else(|| Error::Session(format!("log_dir {}: no episode number left", dir.display())))?;
        let path = dir.join(format!("episode-{n:04}.log"));
        if path.exists() {
            continue;
        }
        let claim = LogClaim::try_take(&path).map_err(|e| Error::io(format!("log_dir {}: cannot claim {}", dir.display(), path.display()), e))?;
        match claim {
            // Written while we looked: not ours to overwrite.
            Some(c) if !path.exists() => return Ok((path, Arc::new(c))),
            _ => continue,
        }
    }
}

/// The highest N of the `episode-N.log` files in `dir` (0: none).
fn highest_episode_log(dir: &Path) -> Result<u64> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(format!("log_dir {}", dir.display()), e))?;
    Ok(entries
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            name.strip_prefix("episode-")?.strip_suffix(".log")?.parse::<u64>().ok()
        })
        .max()
        .unwrap_or(0))
}

/// `first`, or what the loop queued after it: an observation with a newer
/// one (or the episode's end) behind it is stale, the loop having gone on
/// without its answer (issue 34: after a miss stop, `RigEnv.step` returned
/// five queued observations, 0.5 s old, as if they were live, before the end).
fn newest_event(first: Event, events: &Receiver<Event>) -> Event {
    let mut ev = first;
    while matches!(ev, Event::Observation { .. }) {
        match events.try_recv() {
            Ok(next) => ev = next,
            Err(_) => break,
        }
    }
    ev
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obs(cycle: u64) -> Event {
        Event::Observation { obs: [0.0; 4], cycle, t_s: cycle as f64 * 0.005, previous_late: true }
    }

    #[test]
    fn queued_observations_behind_a_newer_one_or_the_end_are_never_returned() {
        let (tx, rx) = mpsc::channel();
        for c in 1..6 {
            tx.send(obs(c)).unwrap();
        }
        tx.send(Event::Failed("stopped".into())).unwrap();
        // The caller comes back for cycle 0's successor after the loop stopped: the end, not cycle 1.
        assert!(matches!(newest_event(obs(0), &rx), Event::Failed(_)));
        for c in 1..4 {
            tx.send(obs(c)).unwrap();
        }
        assert!(matches!(newest_event(obs(0), &rx), Event::Observation { cycle: 3, .. }));
        // Nothing behind it: the observation is live.
        assert!(matches!(newest_event(obs(7), &rx), Event::Observation { cycle: 7, .. }));
    }
}
