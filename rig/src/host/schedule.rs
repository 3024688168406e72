//! The loop's clocking. The rig samples on its own clock and streams one
//! frame per period. The host's schedule is anchored on the first frame's
//! arrival and runs `wake_offset_s` behind the rig's ticks, so each cycle
//! finds that period's frame waiting; a slow phase lock keeps it there if
//! the two clocks drift, and a re-anchor follows a stall. The command
//! answering frame k is latched by the rig at tick k+1, so the whole cycle
//! has `T - wake_offset` to finish.

use std::sync::Arc;
use std::time::Duration;

use env_core::Model;

use crate::error::{Error, Result};
use crate::host::config::HostConfig;
use crate::link::clock::{secs_between, shift, Clock};
use crate::link::framed::Link;
use crate::link::frames::{Frame, Message};
use crate::timing::SPIN_MARGIN;

/// What one cycle found when it woke.
pub struct Cycle {
    pub scheduled: Duration,
    pub wake: Duration,
    pub t_s: f64,
    pub period_error_us: f64,
    pub n_fresh: usize,
    pub frame_age_us: f32,
}

/// What the phase lock did with a cycle's last fresh frame.
pub enum PhaseLock {
    /// Nothing (arrival time unknown) or a slow correction.
    Kept,
    /// A re-anchor after a stall; `lost` periods went by unserved.
    Resync { lost: u64 },
}

/// The schedule: cycle k starts at `anchor + k * period`.
pub struct Schedule {
    clock: Arc<dyn Clock>,
    anchor: Duration,
    period_s: f64,
    wake_offset: Duration,
    deadline: Duration,
    /// Indexes the schedule (deadlines); the loop counts the cycles run.
    k: u64,
    /// This cycle woke late: frames found by its first poll have no usable arrival time.
    blind: Option<Duration>,
    got: Vec<(Frame, Duration)>,
    scratch: Vec<Frame>,
}

impl Schedule {
    /// Says hello until the rig streams, and anchors the schedule on its first frame.
    pub fn start(link: &mut Link, model: &Model, cfg: &HostConfig) -> Result<Schedule> {
        let (first_frame, first_arrival) = connect(link, cfg)?;
        let wake_offset = Duration::from_secs_f64(cfg.wake_offset_s(model));
        Ok(Schedule {
            clock: link.clock(),
            anchor: first_arrival + wake_offset,
            period_s: model.period_s,
            wake_offset,
            deadline: Duration::from_secs_f64(cfg.deadline_s(model)),
            k: 0,
            blind: None,
            got: vec![(first_frame, first_arrival)],
            scratch: Vec::with_capacity(16),
        })
    }

    /// The frames received for this cycle, with their arrival times.
    pub fn received(&self) -> &[(Frame, Duration)] {
        &self.got
    }

    /// The run time of cycle `k` of the schedule, s.
    pub fn t_s(&self) -> f64 {
        self.k as f64 * self.period_s
    }

    /// Waits for the cycle's scheduled start, polling the link (spinning
    /// from shortly before the frame is due, to time its arrival).
    pub fn wait(&mut self, link: &mut Link) -> std::io::Result<Cycle> {
        let scheduled = self.anchor + Duration::from_secs_f64(self.period_s) * self.k as u32;
        if self.k > 0 {
            self.got.clear();
        }
        let spin_from = scheduled.saturating_sub(self.wake_offset + SPIN_MARGIN);
        self.blind = wait_polling(link, spin_from, scheduled, &mut self.got, &mut self.scratch)?;
        let wake = self.clock.now();
        let period_error_us = secs_between(wake, scheduled) * 1e6;
        Ok(Cycle { scheduled, wake, t_s: self.t_s(), period_error_us, n_fresh: 0, frame_age_us: f32::NAN })
    }

    /// A cycle that never ran (the link failed while waiting): now.
    pub fn failed_cycle(&self) -> Cycle {
        let now = self.clock.now();
        Cycle { scheduled: now, wake: now, t_s: self.t_s(), period_error_us: 0.0, n_fresh: 0, frame_age_us: f32::NAN }
    }

    /// Keeps the frames arriving `wake_offset` before the cycle: a slow
    /// correction, or a re-anchor after a stall (periods lost to a late
    /// wake-up are missed deadlines).
    pub fn phase_lock(&mut self, cyc: &Cycle, at: Duration) -> PhaseLock {
        let timed = self.k > 0 && self.blind.is_none_or(|b| at > b);
        if !timed {
            return PhaseLock::Kept; // arrival time unknown (this loop woke late): no phase update
        }
        // Positive when the frame came earlier than the schedule expects.
        let expected = cyc.scheduled.saturating_sub(self.wake_offset);
        let phase_s = secs_between(expected, at);
        if phase_s.abs() < 0.25 * self.period_s {
            self.anchor = shift(self.anchor, (-0.005 * phase_s).clamp(-20e-6, 20e-6));
            return PhaseLock::Kept;
        }
        self.anchor = shift(self.anchor, -phase_s);
        let lost = if phase_s < 0.0 { (-phase_s / self.period_s).floor() as u64 } else { 0 };
        PhaseLock::Resync { lost }
    }

    /// Whether the cycle's command left after its deadline (at `done`).
    pub fn is_late(&self, cyc: &Cycle, done: Duration) -> bool {
        done > cyc.scheduled + self.deadline
    }

    /// On to the next deadline. Woke a whole period late or more: skip the
    /// deadlines already past (no burst of catch-up cycles); returns how
    /// many were skipped, each a missed deadline.
    pub fn advance(&mut self) -> u64 {
        self.k += 1;
        let now = self.clock.now();
        let period = Duration::from_secs_f64(self.period_s);
        let next = self.anchor + period * self.k as u32;
        if now > next + period {
            let behind = (secs_between(now, next) / self.period_s).floor() as u64;
            self.k += behind;
            return behind;
        }
        0
    }
}

/// Says hello until the rig streams; returns its first sensor frame and when it came.
fn connect(link: &mut Link, cfg: &HostConfig) -> Result<(Frame, Duration)> {
    let clock = link.clock();
    let connect_end = clock.now() + Duration::from_secs_f64(cfg.connect_timeout_s);
    loop {
        link.send(Message::Heartbeat)
            .map_err(|e| Error::Link(format!("cannot reach the rig at {}: {e}", link.transport.describe())))?;
        let wait = Duration::from_millis(50).min(connect_end.saturating_sub(clock.now()));
        if let Some(f) = link.wait_for(wait, |f| matches!(f.msg, Message::Sensor(_))).map_err(|e| Error::Link(e.to_string()))? {
            return Ok((f, clock.now()));
        }
        // A refusal that authenticates is the rig's word: no point waiting on.
        if let Some((r, true)) = link.guard.refusal {
            return Err(Error::Link(format!("the rig at {} refused this host: {r}", link.transport.describe())));
        }
        if clock.now() >= connect_end {
            let note = link.silence_note();
            return Err(Error::Link(format!(
                "the rig at {} sent no sensor frame within {:.1} s{}",
                link.transport.describe(),
                cfg.connect_timeout_s,
                if note.is_empty() { String::new() } else { format!(": {note}") }
            )));
        }
    }
}

/// Waits until `deadline`: sleeps until `spin_from`, then spins, polling
/// the link, so that frames arriving in the spin get exact arrival times.
/// Returns when the first poll came, if this thread woke late (the frames
/// it found arrived at some unknown time before).
fn wait_polling(
    link: &mut Link,
    spin_from: Duration,
    deadline: Duration,
    got: &mut Vec<(Frame, Duration)>,
    scratch: &mut Vec<Frame>,
) -> std::io::Result<Option<Duration>> {
    let clock = link.clock();
    let now = clock.now();
    if spin_from > now {
        clock.sleep(spin_from - now);
    }
    let mut blind = None;
    let mut first = true;
    loop {
        scratch.clear();
        link.poll(scratch)?;
        let t = clock.now();
        if first && t > spin_from + Duration::from_micros(200) {
            blind = Some(t);
        }
        first = false;
        got.extend(scratch.drain(..).map(|f| (f, t)));
        if t >= deadline {
            return Ok(blind);
        }
        clock.pause(deadline);
    }
}
