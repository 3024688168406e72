//! The host loop: a fixed-rate 200 Hz cycle that reads the rig's sensor
//! frame, converts it as the simulator's sensor model does, asks the policy,
//! and sends the command; with every safety stop and a record per cycle.
//! The clocking is [`crate::host::schedule`]'s, the conversion
//! [`crate::host::sampler`]'s, the checks [`crate::host::safety`]'s: this
//! file runs them in order, counts, and stops.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use env_core::Model;

use crate::convert::{AmpCoding, RawToObservation};
use crate::error::Result;
use crate::host::config::{check_range, HostConfig};
use crate::host::record::{record, RecordSink};
use crate::host::report::{LiveStatus, RunReport};
use crate::host::round_trip::RoundTrip;
use crate::host::safety::{Reading, Safety};
use crate::host::sampler::Sampler;
use crate::host::schedule::{Cycle, PhaseLock, Schedule};
use crate::host::stop::StopReason;
use crate::link::clock::{secs_between, Clock};
use crate::link::framed::Link;
use crate::link::frames::{status, CommandFrame, Message};
use crate::link::protocol::{safe_stop, select_fresh};
use crate::log::record::flags;
use crate::policy::interface::Policy;

/// The loop's state between cycles.
struct Loop<'a> {
    link: &'a mut Link,
    clock: Arc<dyn Clock>,
    cfg: &'a HostConfig,
    coding: AmpCoding,
    safety: Safety,
    sampler: Sampler,
    schedule: Schedule,
    rep: RunReport,
    missing_periods: u32,
    misses_in_a_row: u32,
    /// The command held from the last fresh cycle.
    command: f64,
    next_status_s: f64,
    win_err: f64,
    win_comp: f64,
    bad_at_start: u64,
    rejected_at_start: u64,
    /// `rejected_frames` at the last fresh reading.
    rejected_at_fresh: u64,
    /// The cycles run (the schedule indexes the deadlines).
    cycle: u64,
    round_trip: RoundTrip,
}

/// Runs `policy` on the rig behind `link` for `cfg.seconds`, or until a
/// safety stop. Returns the report; `Err` only if the run could not start
/// (a bad option, an unreachable rig). The loop runs on the link's clock.
pub fn run_loop(
    link: &mut Link,
    model: &Model,
    policy: &mut dyn Policy,
    cfg: &HostConfig,
    log: Option<&mut dyn RecordSink>,
    stop: &AtomicBool,
    on_status: &mut dyn FnMut(&LiveStatus),
) -> Result<RunReport> {
    cfg.validate(model)?;
    let range_rad = check_range(policy.operating_range_rad())?;
    let coding = AmpCoding::from_model(model)?;
    let convert = RawToObservation::new(model, cfg.calibration)?;
    if cfg.realtime_priority > 0 && !link.clock().is_virtual() {
        if let Err(e) = crate::timing::make_realtime(cfg.realtime_priority) {
            eprintln!("warning: {e}");
        }
    }
    let schedule = Schedule::start(link, model, cfg)?;
    policy.reset();
    let mut lp = Loop {
        clock: link.clock(),
        bad_at_start: link.decoder.bad_frames,
        rejected_at_start: link.guard.rejected.unauthentic(),
        rejected_at_fresh: 0,
        link,
        cfg,
        coding,
        safety: Safety::new(cfg, range_rad, model.period_s),
        sampler: Sampler::new(convert),
        schedule,
        rep: RunReport::default(),
        missing_periods: 0,
        misses_in_a_row: 0,
        command: 0.0,
        next_status_s: cfg.status_interval_s,
        win_err: 0.0,
        win_comp: 0.0,
        cycle: 0,
        round_trip: RoundTrip::new(cfg.round_trip_bound_s(model)),
    };
    let reason = lp.cycles(policy, log, stop, on_status);
    lp.rep.reason = Some(reason);
    lp.rep.final_obs = lp.sampler.last_obs;
    lp.rep.max_round_trip_us = lp.round_trip.max_us;
    Ok(lp.rep)
}

/// What a cycle sent: the coded command, the command it stands for, its
/// sequence number, and whether the policy answered late.
struct Sent {
    code: i32,
    command: f64,
    seq: u32,
    late: bool,
}

const NOTHING_SENT: Sent = Sent { code: 0, command: 0.0, seq: 0, late: false };

impl Loop<'_> {
    /// The cycles, until one stops the run; returns why.
    fn cycles(
        &mut self,
        policy: &mut dyn Policy,
        mut log: Option<&mut dyn RecordSink>,
        stop: &AtomicBool,
        on_status: &mut dyn FnMut(&LiveStatus),
    ) -> StopReason {
        loop {
            let cyc = match self.wait_for_cycle() {
                Ok(c) => c,
                // The cycle never ran: stop with the last sample we have.
                Err(e) => return self.stop(&self.schedule.failed_cycle(), StopReason::Link(e.to_string()), flags::CYCLE, 0.0, &mut log),
            };
            let (spike, cyc) = self.ingest(cyc, &mut log);
            let log_failed = log.as_ref().and_then(|l| l.failure()).map(StopReason::LogFailed);
            let mut reason = log_failed.or(spike).or_else(|| self.safety.check(&self.reading(&cyc), stop));
            let mut fl = flags::CYCLE | if cyc.n_fresh > 0 { flags::FRESH } else { 0 };
            let mut sent = NOTHING_SENT;
            if reason.is_none() {
                match self.act_and_send(policy, &cyc) {
                    Ok(s) => sent = s,
                    Err(r) => reason = Some(r),
                }
            }
            let (compute_us, on_time) = self.account_deadline(&cyc, sent.late, &mut fl);
            // Checked before an on-time cycle ends the run of misses: the
            // deadlines a stall skipped (counted by `next_cycle` and the
            // phase lock) are misses in a row with the late cycle before
            // them, though the cycle after the stall is on time.
            if reason.is_none() && self.misses_in_a_row > self.cfg.max_consecutive_misses {
                reason = Some(StopReason::DeadlineMisses { in_a_row: self.misses_in_a_row });
            }
            if on_time {
                self.misses_in_a_row = 0;
            }
            if let Some(r) = reason {
                return self.stop(&cyc, r, fl, compute_us, &mut log);
            }
            if let Some(l) = log.as_mut() {
                l.append(record(self.cycle, cyc.t_s, fl, &self.sampler, sent.code, sent.command, sent.seq, cyc.period_error_us, compute_us, cyc.frame_age_us));
            }
            self.status(&cyc, sent.command, on_status);
            self.next_cycle();
        }
    }

    /// Waits for the cycle's start; an I/O error of the link ends the run
    /// (a [`StopReason::Link`]).
    fn wait_for_cycle(&mut self) -> std::io::Result<Cycle> {
        let cyc = self.schedule.wait(self.link)?;
        self.rep.period_error.push(cyc.period_error_us);
        self.win_err = self.win_err.max(cyc.period_error_us);
        Ok(cyc)
    }

    /// What the safety checks look at this cycle.
    fn reading(&self, cyc: &Cycle) -> Reading {
        Reading {
            obs: self.sampler.last_obs,
            frame: self.sampler.last_frame,
            fresh: cyc.n_fresh > 0,
            missing_periods: self.missing_periods,
            bad_frames: self.rep.bad_frames,
            rejected_frames: self.rep.rejected_frames - self.rejected_at_fresh,
            t_s: cyc.t_s,
        }
    }

    /// Converts the fresh sensor frames in sample order and runs the phase
    /// lock; older frames drained in the same cycle are logged, not acted
    /// on. Returns a sensor spike if one of them jumped, or a command round
    /// trip over its bound that one of them shows.
    fn ingest(&mut self, mut cyc: Cycle, log: &mut Option<&mut dyn RecordSink>) -> (Option<StopReason>, Cycle) {
        let fresh = select_fresh(self.schedule.received(), self.sampler.last_seq);
        let mut spike = None;
        cyc.n_fresh = fresh.len();
        for (i, f) in fresh.iter().enumerate() {
            let taken = self.sampler.take(f);
            self.rep.frames_lost += taken.gap.saturating_sub(1) as u64;
            self.rep.frames_received += 1;
            if !taken.first && spike.is_none() {
                spike = self.safety.spike(&taken.prev_obs, &taken.obs, taken.gap);
            }
            if let Some(us) = self.round_trip.echo(f.2, f.0.command_seq) {
                spike.get_or_insert(StopReason::CommandRoundTrip { round_trip_s: us * 1e-6, bound_s: self.round_trip.bound_s() });
            }
            if i + 1 == cyc.n_fresh {
                cyc.frame_age_us = (secs_between(cyc.wake, f.3) * 1e6) as f32;
                self.phase_lock(&cyc, f.3);
            } else if let Some(l) = log.as_mut() {
                l.append(record(self.cycle, cyc.t_s, flags::FRESH, &self.sampler, 0, 0.0, 0, 0.0, 0.0, 0.0));
            }
        }
        self.count_readings(&cyc);
        (spike, cyc)
    }

    /// The phase lock on the cycle's last fresh frame, its misses counted.
    fn phase_lock(&mut self, cyc: &Cycle, at: std::time::Duration) {
        if let PhaseLock::Resync { lost } = self.schedule.phase_lock(cyc, at) {
            self.rep.deadline_misses += lost;
            self.misses_in_a_row = self.misses_in_a_row.saturating_add(lost.min(u32::MAX as u64) as u32);
            self.rep.resyncs += 1;
        }
    }

    /// The report's figures of this cycle's readings, and the periods in a row without one.
    fn count_readings(&mut self, cyc: &Cycle) {
        let obs = self.sampler.last_obs;
        if cyc.n_fresh > 0 && self.sampler.last_frame.status & status::WATCHDOG != 0 {
            // The rig zeroed the motor after 3 periods without a command; the
            // next command re-enables it. Counted, not a stop by itself: the
            // deadline and angle checks decide whether to go on.
            self.rep.rig_watchdog_frames += 1;
        }
        if cyc.n_fresh == 0 {
            self.missing_periods += 1;
        } else {
            self.missing_periods = 0;
            self.rep.max_abs_x_m = self.rep.max_abs_x_m.max(obs[0].abs());
            self.rep.max_abs_theta_rad = self.rep.max_abs_theta_rad.max(obs[2].abs());
            if cyc.t_s >= self.cfg.seconds - 10.0 {
                self.rep.max_abs_x_last_10s_m = self.rep.max_abs_x_last_10s_m.max(obs[0].abs());
            }
        }
        self.rep.bad_frames = self.link.decoder.bad_frames - self.bad_at_start;
        self.rep.rejected_frames = self.link.guard.rejected.unauthentic() - self.rejected_at_start;
        if cyc.n_fresh > 0 {
            self.rejected_at_fresh = self.rep.rejected_frames;
        }
    }

    /// Asks the policy (a stale cycle holds the last command: zero-order
    /// hold until the timeout) and sends the command.
    fn act_and_send(&mut self, policy: &mut dyn Policy, cyc: &Cycle) -> std::result::Result<Sent, StopReason> {
        let mut late = false;
        if cyc.n_fresh > 0 {
            self.command = policy.act_at(&self.sampler.last_obs, cyc.t_s);
            late = policy.answer_was_late();
        }
        if !self.command.is_finite() {
            return Err(StopReason::PolicyFailed { value: self.command });
        }
        let (code, command) = self.coding.encode(self.command);
        let msg = Message::Command(CommandFrame { set_point_code: code, enable: true, sensor_seq: self.sampler.last_seq.unwrap_or(0) });
        match self.link.send(msg) {
            Ok(seq) => {
                if self.sampler.last_seq.is_some() {
                    self.round_trip.sent(seq, self.sampler.last_rig_time_us, self.sampler.last_at, self.clock.now());
                }
                Ok(Sent { code, command, seq, late })
            }
            Err(e) => Err(StopReason::Link(e.to_string())),
        }
    }

    /// Counts a missed deadline (command out late, or a late answer);
    /// returns the cycle's compute time, us, and whether it was on time
    /// (the caller ends the run of misses after checking it).
    fn account_deadline(&mut self, cyc: &Cycle, policy_late: bool, fl: &mut u8) -> (f64, bool) {
        let done = self.clock.now();
        let compute_us = secs_between(done, cyc.wake) * 1e6;
        self.rep.compute.push(compute_us);
        self.win_comp = self.win_comp.max(compute_us);
        if policy_late || self.schedule.is_late(cyc, done) {
            *fl |= flags::MISSED;
            self.rep.deadline_misses += 1;
            self.misses_in_a_row += 1;
            (compute_us, false)
        } else {
            (compute_us, true)
        }
    }

    /// Zeroes the command in this very cycle, disables the motor, and logs
    /// the cycle as the stop.
    fn stop(&mut self, cyc: &Cycle, reason: StopReason, fl: u8, compute_us: f64, log: &mut Option<&mut dyn RecordSink>) -> StopReason {
        let cmd_seq = safe_stop(self.link, self.sampler.last_seq.unwrap_or(0)).unwrap_or(0);
        if let Some(l) = log.as_mut() {
            l.append(record(self.cycle, cyc.t_s, fl | flags::STOP, &self.sampler, 0, 0.0, cmd_seq, cyc.period_error_us, compute_us, cyc.frame_age_us));
        }
        self.rep.cycles = self.cycle + 1;
        reason
    }

    /// The live status line, when due.
    fn status(&mut self, cyc: &Cycle, command: f64, on_status: &mut dyn FnMut(&LiveStatus)) {
        if !(self.cfg.status_interval_s > 0.0 && cyc.t_s >= self.next_status_s) {
            return;
        }
        self.next_status_s += self.cfg.status_interval_s;
        on_status(&LiveStatus {
            t_s: cyc.t_s,
            x_m: self.sampler.last_obs[0],
            theta_rad: self.sampler.last_obs[2],
            command,
            max_period_error_us: self.win_err,
            max_compute_us: self.win_comp,
            deadline_misses: self.rep.deadline_misses,
        });
        self.win_err = 0.0;
        self.win_comp = 0.0;
    }

    /// On to the next deadline; the ones skipped after a stall are missed.
    fn next_cycle(&mut self) {
        self.cycle += 1;
        let behind = self.schedule.advance();
        self.rep.deadline_misses += behind;
        self.misses_in_a_row = self.misses_in_a_row.saturating_add(behind.min(u32::MAX as u64) as u32);
    }
}
