//! The loop's side of a step-wise session: a policy that hands each
//! observation to the caller as an [`Event`] and waits for its answer, at
//! most `action_timeout_s` (a late answer is dropped and the previous
//! command held, as in a stale cycle).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::host::report::RunReport;
use crate::link::clock::Clock;
use crate::policy::interface::Policy;
use crate::stage::Stage;

/// One observation the caller must answer, or the end of the episode.
#[derive(Debug, Clone)]
pub enum Event {
    /// A start-up stage began.
    Stage(Stage),
    /// A cycle's observation `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`
    /// at run time `t_s`; answer with `Session::act`.
    Observation { obs: [f64; 4], cycle: u64, t_s: f64, previous_late: bool },
    /// The run ended (its reason says why; every reason but `Completed` is
    /// a safety stop), with its log.
    Ended { report: Box<RunReport>, log_path: PathBuf, log_records: u64 },
    /// The episode could not start: the start-up failed or the rig is
    /// unreachable. The error as text: an event is `Clone`, and the
    /// `Error` it came from may hold an I/O error, which is not.
    Failed(String),
}

/// The caller's answer to one cycle: the command, and (virtual time only)
/// how long the caller took, s; `None` when the caller went on without
/// answering (it called `Session::next_event` instead of `Session::act`).
pub type Answer = (u64, Option<f64>, f64);

/// The loop's policy: hands each observation to the caller, waits for its answer.
pub struct ChannelPolicy {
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
    /// The loop's end of the channels: observations go to `events`, answers
    /// come from `actions`, and a caller gone sets `stop`. An answer later
    /// than `timeout` is dropped; `clock` tells whether time is virtual.
    pub fn new(
        events: Sender<Event>,
        actions: Receiver<Answer>,
        clock: Arc<dyn Clock>,
        stop: Arc<AtomicBool>,
        timeout: Duration,
        range_rad: f64,
        name: String,
    ) -> ChannelPolicy {
        ChannelPolicy { events, actions, clock, stop, cycle: 0, held: 0.0, late: false, timeout, range_rad, name }
    }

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
