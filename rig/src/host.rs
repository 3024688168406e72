//! The host loop: a fixed-rate 200 Hz cycle that reads the rig's sensor
//! frame, converts it as the simulator's sensor model does, asks the policy,
//! and sends the command; with every safety stop and a record per cycle.
//!
//! Clocking: the rig samples on its own clock and streams one frame per
//! period. The host's schedule is anchored on the first frame's arrival and
//! runs `wake_offset_s` behind the rig's ticks, so each cycle finds that
//! period's frame waiting; a slow phase lock keeps it there if the two
//! clocks drift. The command answering frame k is latched by the rig at
//! tick k+1, so the whole cycle has `T - wake_offset` to finish.

use std::fmt;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use env_core::{Cause, Model, Termination};

use crate::clock::{secs_between, shift, Clock};
use crate::convert::{AmpCoding, Calibration, RawToObservation};
use crate::log::{flags, LogWriter, Record};
use crate::policy::Policy;
use crate::protocol::{status, CommandFrame, FaultCode, Frame, Message, SensorFrame};
use crate::timing::{Samples, SPIN_MARGIN};
use crate::transport::Link;
use crate::Error;

#[derive(Debug, Clone, PartialEq)]
pub struct HostConfig {
    /// Run length, s.
    pub seconds: f64,
    /// Stop when no sensor frame came for this many periods.
    pub sensor_timeout_periods: u32,
    /// Stop when more deadlines than this are missed in a row.
    pub max_consecutive_misses: u32,
    /// A cycle misses its deadline when its command leaves later than this
    /// fraction of the control period after the cycle's scheduled start (the
    /// rig latches it at the next tick, `1 - wake_offset_periods` later): a
    /// fraction, so that a profile with another period gets its own deadline.
    pub deadline_periods: f64,
    /// Stop when |x| reaches this, m (the rig's soft-limit switch).
    pub soft_limit_m: f64,
    /// A jump of the angle reading larger than this in one period is a
    /// sensor fault (60 rad/s is beyond what the pendulum can do), rad.
    pub max_angle_step_rad: f64,
    /// Same for the cart position, m.
    pub max_position_step_m: f64,
    /// How far behind the rig's sample tick the host cycle runs, as a
    /// fraction of the control period.
    pub wake_offset_periods: f64,
    /// How long to wait for the rig's first frame, s.
    pub connect_timeout_s: f64,
    pub calibration: Calibration,
    /// Live status every this many seconds (0: never).
    pub status_interval_s: f64,
    /// SCHED_FIFO priority of the loop thread (0: normal scheduling).
    pub realtime_priority: i32,
}

impl HostConfig {
    pub fn new(seconds: f64) -> Self {
        HostConfig {
            seconds,
            sensor_timeout_periods: 3,
            max_consecutive_misses: 5,
            deadline_periods: 0.5,
            soft_limit_m: 0.5,
            max_angle_step_rad: 0.3,
            max_position_step_m: 0.05,
            wake_offset_periods: 0.2,
            connect_timeout_s: 2.0,
            calibration: Calibration::default(),
            status_interval_s: 0.0,
            realtime_priority: 80,
        }
    }

    /// The defaults for `model`'s rig: its soft limit (the switch position),
    /// not the report rig's 0.5 m.
    pub fn for_model(model: &Model, seconds: f64) -> Self {
        let mut c = HostConfig::new(seconds);
        c.soft_limit_m = host_soft_limit_m(model);
        c
    }

    /// The deadline, s after the cycle's scheduled start.
    pub fn deadline_s(&self, model: &Model) -> f64 {
        self.deadline_periods * model.period_s
    }

    /// The wake offset behind the rig's tick, s.
    pub fn wake_offset_s(&self, model: &Model) -> f64 {
        self.wake_offset_periods * model.period_s
    }

    /// Refuses every bound or time that is not finite or out of its range
    /// (a NaN bound would switch its stop off), naming the field.
    pub fn validate(&self, model: &Model) -> crate::Result<()> {
        use crate::check::{above, count, within, MAX_SECONDS};
        check_model(model)?;
        above("seconds", self.seconds, 0.0, MAX_SECONDS, "s")?;
        count("sensor_timeout_periods", self.sensor_timeout_periods as u64, 1, 100_000)?;
        above("deadline_periods", self.deadline_periods, 0.0, 1.0, "periods")?;
        within("wake_offset_periods", self.wake_offset_periods, 0.0, 0.9, "periods")?;
        let limit = host_soft_limit_m(model);
        above("soft_limit_m", self.soft_limit_m, 0.0, limit, "m (inside the rig's soft-limit switches and rail)")?;
        above("max_angle_step_rad", self.max_angle_step_rad, 0.0, 2.0 * std::f64::consts::PI, "rad")?;
        above("max_position_step_m", self.max_position_step_m, 0.0, 2.0 * model.rail_half_length_m, "m")?;
        above("connect_timeout_s", self.connect_timeout_s, 0.0, 3600.0, "s")?;
        within("status_interval_s", self.status_interval_s, 0.0, MAX_SECONDS, "s")?;
        count("realtime_priority", self.realtime_priority.max(-1) as u64, 0, 99)
            .map_err(|_| Error::config("realtime_priority", format!("must be in [0, 99], got {}", self.realtime_priority)))?;
        within("calibration.angle_offset_rad", self.calibration.angle_offset_rad, -std::f64::consts::PI, std::f64::consts::PI, "rad")?;
        Ok(())
    }
}

/// Where the host stops the cart: the profile's soft-limit switch, or the
/// rail's end on a rig without switches.
pub fn host_soft_limit_m(model: &Model) -> f64 {
    if model.soft_limit_m.is_finite() {
        model.soft_limit_m.min(model.rail_half_length_m)
    } else {
        model.rail_half_length_m
    }
}

/// The profile's limits make sense for a rig: a soft limit inside the rail
/// (a switch at 50 m on a 0.77 m rail never trips; one at 0 never lets the
/// motor run).
pub fn check_model(model: &Model) -> crate::Result<()> {
    if model.soft_limit_m.is_finite() {
        crate::check::above(
            "profile effects.soft_limit.soft_limit_m",
            model.soft_limit_m,
            0.0,
            model.rail_half_length_m,
            "m (inside the rail: rig.rail_half_length_m)",
        )?;
    }
    crate::check::above("profile rig.control_period_s", model.period_s, 0.0, 1.0, "s")?;
    Ok(())
}

/// The policy's operating range: NaN would turn the angle stop off.
pub fn check_range(range_rad: f64) -> crate::Result<f64> {
    if range_rad > 0.0 {
        Ok(range_rad)
    } else {
        Err(Error::config("operating range (angle range)", format!("must be a number > 0 rad (inf: no angle stop), got {range_rad}")))
    }
}

/// Why a run ended. Every reason but `Completed` is a safety stop.
#[derive(Debug, Clone, PartialEq)]
pub enum StopReason {
    Completed,
    SoftLimit { x_m: f64 },
    AngleOutOfRange { theta_rad: f64, range_rad: f64 },
    SensorTimeout { periods: u32, bad_frames: u64 },
    SensorSpike { what: &'static str, step: f64, limit: f64 },
    DeadlineMisses { in_a_row: u32 },
    RigFault { code: FaultCode, status: u16 },
    UserStop,
    PolicyFailed { value: f64 },
    Link(String),
}

impl StopReason {
    pub fn is_safety_stop(&self) -> bool {
        !matches!(self, StopReason::Completed)
    }
}

impl fmt::Display for StopReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StopReason::Completed => write!(f, "run completed"),
            StopReason::SoftLimit { x_m } => write!(f, "stopped: cart at x = {x_m:+.3} m passed the soft limit"),
            StopReason::AngleOutOfRange { theta_rad, range_rad } => write!(
                f,
                "stopped: pendulum angle {theta_rad:+.3} rad left the policy's operating range +-{range_rad:.3} rad"
            ),
            StopReason::SensorTimeout { periods, bad_frames } => write!(
                f,
                "stopped: no valid sensor frame for {periods} periods (rig disconnected or silent; {bad_frames} malformed frames received)"
            ),
            StopReason::SensorSpike { what, step, limit } => {
                write!(f, "stopped: sensor spike: {what} jumped by {step:.3} in one period (limit {limit:.3})")
            }
            StopReason::DeadlineMisses { in_a_row } => write!(f, "stopped: {in_a_row} deadlines missed in a row"),
            StopReason::RigFault { code, status } => {
                write!(f, "stopped: the rig reports fault {code:?} (status 0x{status:04x})")
            }
            StopReason::UserStop => write!(f, "stopped by the user (Ctrl-C)"),
            StopReason::PolicyFailed { value } => write!(f, "stopped: the policy returned {value}"),
            StopReason::Link(e) => write!(f, "stopped: link error: {e}"),
        }
    }
}

/// What a run did, with its timing.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    pub reason: Option<StopReason>,
    pub cycles: u64,
    pub frames_received: u64,
    /// Sensor sequence numbers never seen.
    pub frames_lost: u64,
    pub bad_frames: u64,
    pub deadline_misses: u64,
    /// Wake-up minus scheduled start, us, per cycle.
    pub period_error: Samples,
    /// Wake-up to command sent, us, per cycle.
    pub compute: Samples,
    pub max_abs_x_m: f64,
    pub max_abs_theta_rad: f64,
    /// Sensor frames that showed the rig's watchdog holding the output at zero.
    pub rig_watchdog_frames: u64,
    /// Times the schedule was re-anchored on the rig's frames after a stall.
    pub resyncs: u64,
    /// |x| over the last 10 s of the run, m.
    pub max_abs_x_last_10s_m: f64,
    /// The observation of the last cycle (the one that stopped the run).
    pub final_obs: [f64; 4],
}

impl RunReport {
    pub fn reason(&self) -> &StopReason {
        self.reason.as_ref().unwrap_or(&StopReason::Completed)
    }
}

/// One line of live status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiveStatus {
    pub t_s: f64,
    pub x_m: f64,
    pub theta_rad: f64,
    pub command: f64,
    /// Largest period error since the last status, us.
    pub max_period_error_us: f64,
    /// Largest compute latency since the last status, us.
    pub max_compute_us: f64,
    pub deadline_misses: u64,
}

impl fmt::Display for LiveStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "t {:6.2} s  theta {:+.4} rad  x {:+.4} m  u {:+7.3}  period err max {:6.1} us  compute max {:6.1} us  misses {}",
            self.t_s, self.theta_rad, self.x_m, self.command, self.max_period_error_us, self.max_compute_us, self.deadline_misses
        )
    }
}

/// How many times a stop command is sent (the rig latches the newest; the
/// repeats cover a lost datagram).
pub const STOP_REPEATS: usize = 3;

/// Zeroes the command and disables the motor: the stop command, sent
/// [`STOP_REPEATS`] times, each attempted even when one fails (a link error
/// must not keep the others from going out). The one safe stop of the host
/// loop and the start-up. Returns the sequence number of the last one sent.
pub fn safe_stop(link: &mut Link, sensor_seq: u32) -> Option<u32> {
    let cmd = Message::Command(CommandFrame { set_point_code: 0, enable: false, sensor_seq });
    let mut last = None;
    for _ in 0..STOP_REPEATS {
        if let Ok(s) = link.send(cmd) {
            last = Some(s);
        }
    }
    last
}

/// Where the loop's records go: the crash-safe [`LogWriter`], or memory
/// (the simulation harness, which checks every record of 10 000 runs).
pub trait RecordSink {
    fn append(&mut self, r: Record);
}

impl RecordSink for LogWriter {
    fn append(&mut self, r: Record) {
        LogWriter::append(self, r)
    }
}

impl RecordSink for Vec<Record> {
    fn append(&mut self, r: Record) {
        self.push(r)
    }
}

/// The conversion state and the checks on consecutive readings.
struct Sampler {
    convert: RawToObservation,
    last_seq: Option<u32>,
    last_obs: [f64; 4],
    last_frame: SensorFrame,
    last_rig_time_us: u64,
}

/// What one cycle found when it woke.
struct Cycle {
    scheduled: Duration,
    wake: Duration,
    t_s: f64,
    period_error_us: f64,
    n_fresh: usize,
    frame_age_us: f32,
}

/// The loop's state between cycles.
struct Loop<'a> {
    link: &'a mut Link,
    clock: Arc<dyn Clock>,
    cfg: &'a HostConfig,
    coding: AmpCoding,
    period_s: f64,
    wake_offset: Duration,
    deadline: Duration,
    /// The task spec's termination, applied to the measured values: the
    /// policy's operating range and the host's soft limit.
    termination: Termination,
    sampler: Sampler,
    rep: RunReport,
    /// The schedule: cycle k starts at `anchor + k * period`.
    anchor: Duration,
    got: Vec<(Frame, Duration)>,
    scratch: Vec<Frame>,
    missing_periods: u32,
    misses_in_a_row: u32,
    /// The command held from the last fresh cycle.
    command: f64,
    next_status_s: f64,
    win_err: f64,
    win_comp: f64,
    bad_at_start: u64,
    /// k indexes the schedule (deadlines); `cycle` counts the cycles run.
    k: u64,
    cycle: u64,
    /// This cycle woke late: frames found by its first poll have no usable arrival time.
    blind: Option<Duration>,
}

/// Runs `policy` on the rig behind `link` for `cfg.seconds`, or until a
/// safety stop. Returns the report; `Err` only if the run could not start
/// (a bad option, an unreachable rig). The loop runs on the link's clock.
pub fn run(
    link: &mut Link,
    model: &Model,
    policy: &mut dyn Policy,
    cfg: &HostConfig,
    log: Option<&mut dyn RecordSink>,
    stop: &AtomicBool,
    on_status: &mut dyn FnMut(&LiveStatus),
) -> crate::Result<RunReport> {
    cfg.validate(model)?;
    let range_rad = check_range(policy.operating_range_rad())?;
    let coding = AmpCoding::from_model(model)?;
    let convert = RawToObservation::new(model, cfg.calibration)?;
    if cfg.realtime_priority > 0 && !link.clock().is_virtual() {
        if let Err(e) = crate::timing::make_realtime(cfg.realtime_priority) {
            eprintln!("warning: {e}");
        }
    }
    let (first_frame, first_arrival) = connect(link, cfg)?;
    policy.reset();
    let wake_offset = Duration::from_secs_f64(cfg.wake_offset_s(model));
    let mut lp = Loop {
        clock: link.clock(),
        bad_at_start: link.decoder.bad_frames,
        link,
        cfg,
        coding,
        period_s: model.period_s,
        wake_offset,
        deadline: Duration::from_secs_f64(cfg.deadline_s(model)),
        termination: Termination { max_angle_rad: range_rad, x_limit_m: cfg.soft_limit_m, max_steps: u64::MAX },
        sampler: Sampler { convert, last_seq: None, last_obs: [0.0; 4], last_frame: NO_FRAME, last_rig_time_us: 0 },
        rep: RunReport::default(),
        anchor: first_arrival + wake_offset,
        got: vec![(first_frame, first_arrival)],
        scratch: Vec::with_capacity(16),
        missing_periods: 0,
        misses_in_a_row: 0,
        command: 0.0,
        next_status_s: cfg.status_interval_s,
        win_err: 0.0,
        win_comp: 0.0,
        k: 0,
        cycle: 0,
        blind: None,
    };
    let reason = lp.cycles(policy, log, stop, on_status);
    lp.rep.reason = Some(reason);
    lp.rep.final_obs = lp.sampler.last_obs;
    Ok(lp.rep)
}

const NO_FRAME: SensorFrame = SensorFrame {
    encoder_counts: 0,
    adc_angle_code: 0,
    amp_readback_code: 0,
    latched_set_point_code: 0,
    command_seq: 0,
    status: 0,
    fault: FaultCode::None,
};

/// Says hello until the rig streams; returns its first sensor frame and when it came.
fn connect(link: &mut Link, cfg: &HostConfig) -> crate::Result<(Frame, Duration)> {
    let clock = link.clock();
    let connect_end = clock.now() + Duration::from_secs_f64(cfg.connect_timeout_s);
    loop {
        link.send(Message::Heartbeat)
            .map_err(|e| Error::Link(format!("cannot reach the rig at {}: {e}", link.transport.describe())))?;
        let wait = Duration::from_millis(50).min(connect_end.saturating_sub(clock.now()));
        if let Some(f) = link.wait_for(wait, |f| matches!(f.msg, Message::Sensor(_))).map_err(|e| Error::Link(e.to_string()))? {
            return Ok((f, clock.now()));
        }
        if clock.now() >= connect_end {
            return Err(Error::Link(format!(
                "the rig at {} sent no sensor frame within {:.1} s",
                link.transport.describe(),
                cfg.connect_timeout_s
            )));
        }
    }
}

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
                Err(e) => {
                    // The cycle never ran: stop with the last sample we have.
                    let cyc = Cycle { scheduled: self.clock.now(), wake: self.clock.now(), t_s: self.k as f64 * self.period_s, period_error_us: 0.0, n_fresh: 0, frame_age_us: f32::NAN };
                    return self.stop(&cyc, StopReason::Link(e.to_string()), flags::CYCLE, 0.0, &mut log);
                }
            };
            let (fresh_reason, cyc) = self.ingest(cyc, &mut log);
            let mut reason = fresh_reason.or_else(|| self.safety_check(&cyc, stop));
            let mut fl = flags::CYCLE | if cyc.n_fresh > 0 { flags::FRESH } else { 0 };
            let mut sent = (0, 0.0);
            let mut cmd_seq = 0;
            let mut late = false;
            if reason.is_none() {
                match self.act_and_send(policy, &cyc) {
                    Ok((s, seq, l)) => (sent, cmd_seq, late) = (s, seq, l),
                    Err(r) => reason = Some(r),
                }
            }
            let compute_us = self.account_deadline(&cyc, late, &mut fl);
            if reason.is_none() && self.misses_in_a_row > self.cfg.max_consecutive_misses {
                reason = Some(StopReason::DeadlineMisses { in_a_row: self.misses_in_a_row });
            }
            if let Some(r) = reason {
                return self.stop(&cyc, r, fl, compute_us, &mut log);
            }
            if let Some(l) = log.as_mut() {
                l.append(record(self.cycle, cyc.t_s, fl, &self.sampler, sent.0, sent.1, cmd_seq, cyc.period_error_us, compute_us, cyc.frame_age_us));
            }
            self.status(&cyc, sent.1, on_status);
            self.next_cycle();
        }
    }

    /// Waits for the cycle's scheduled start, polling the link (spinning
    /// from shortly before the frame is due, to time its arrival). An I/O
    /// error of the link ends the run (a [`StopReason::Link`]).
    fn wait_for_cycle(&mut self) -> std::io::Result<Cycle> {
        let scheduled = self.anchor + Duration::from_secs_f64(self.period_s) * self.k as u32;
        if self.k > 0 {
            self.got.clear();
        }
        let spin_from = scheduled.saturating_sub(self.wake_offset + SPIN_MARGIN);
        let blind = wait_polling(self.link, spin_from, scheduled, &mut self.got, &mut self.scratch)?;
        let wake = self.clock.now();
        let period_error_us = secs_between(wake, scheduled) * 1e6;
        self.rep.period_error.push(period_error_us);
        self.win_err = self.win_err.max(period_error_us);
        let t_s = self.k as f64 * self.period_s;
        self.blind = blind;
        Ok(Cycle { scheduled, wake, t_s, period_error_us, n_fresh: 0, frame_age_us: f32::NAN })
    }

    /// Converts the fresh sensor frames in sample order and runs the phase
    /// lock; older frames drained in the same cycle are logged, not acted
    /// on. Returns a sensor spike if one of them jumped.
    fn ingest(&mut self, mut cyc: Cycle, log: &mut Option<&mut dyn RecordSink>) -> (Option<StopReason>, Cycle) {
        let fresh = select_fresh(&self.got, self.sampler.last_seq);
        let mut spike = None;
        cyc.n_fresh = fresh.len();
        for (i, (s, seq, rig_us, at)) in fresh.iter().enumerate() {
            let gap = self.sampler.last_seq.map_or(1, |l| seq.wrapping_sub(l));
            self.rep.frames_lost += gap.saturating_sub(1) as u64;
            self.rep.frames_received += 1;
            let prev_obs = self.sampler.last_obs;
            let first = self.sampler.last_seq.is_none();
            let obs = self.sampler.convert.observe(s.encoder_counts as i64, s.adc_angle_code as i64, gap);
            self.sampler.last_seq = Some(*seq);
            self.sampler.last_obs = obs;
            self.sampler.last_frame = *s;
            self.sampler.last_rig_time_us = *rig_us;
            if !first && spike.is_none() {
                spike = self.spike(&prev_obs, &obs, gap);
            }
            if i + 1 == cyc.n_fresh {
                cyc.frame_age_us = (secs_between(cyc.wake, *at) * 1e6) as f32;
                self.phase_lock(&cyc, *at);
            } else if let Some(l) = log.as_mut() {
                l.append(record(self.cycle, cyc.t_s, flags::FRESH, &self.sampler, 0, 0.0, 0, 0.0, 0.0, 0.0));
            }
        }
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
        (spike, cyc)
    }

    /// A jump of a reading no physical motion can make in `gap` periods.
    fn spike(&self, prev: &[f64; 4], obs: &[f64; 4], gap: u32) -> Option<StopReason> {
        let dth = env_core::sensors::wrap_angle(obs[2] - prev[2]).abs();
        let dx = (obs[0] - prev[0]).abs();
        if dth > self.cfg.max_angle_step_rad * gap as f64 {
            Some(StopReason::SensorSpike { what: "angle (rad)", step: dth, limit: self.cfg.max_angle_step_rad })
        } else if dx > self.cfg.max_position_step_m * gap as f64 {
            Some(StopReason::SensorSpike { what: "cart position (m)", step: dx, limit: self.cfg.max_position_step_m })
        } else {
            None
        }
    }

    /// Keeps the frames arriving `wake_offset` before the cycle: a slow
    /// correction, or a re-anchor after a stall (periods lost to a late
    /// wake-up are missed deadlines).
    fn phase_lock(&mut self, cyc: &Cycle, at: Duration) {
        let timed = self.k > 0 && self.blind.is_none_or(|b| at > b);
        if !timed {
            return; // arrival time unknown (this loop woke late): no phase update
        }
        // Positive when the frame came earlier than the schedule expects.
        let expected = cyc.scheduled.saturating_sub(self.wake_offset);
        let phase_s = secs_between(expected, at);
        if phase_s.abs() < 0.25 * self.period_s {
            self.anchor = shift(self.anchor, (-0.005 * phase_s).clamp(-20e-6, 20e-6));
            return;
        }
        self.anchor = shift(self.anchor, -phase_s);
        if phase_s < 0.0 {
            let lost = (-phase_s / self.period_s).floor() as u64;
            self.rep.deadline_misses += lost;
            self.misses_in_a_row += lost as u32;
        }
        self.rep.resyncs += 1;
    }

    /// The safety checks, most urgent first.
    fn safety_check(&self, cyc: &Cycle, stop: &AtomicBool) -> Option<StopReason> {
        let obs = self.sampler.last_obs;
        let frame = self.sampler.last_frame;
        let fresh = cyc.n_fresh > 0;
        if stop.load(Ordering::Relaxed) {
            Some(StopReason::UserStop)
        } else if self.missing_periods >= self.cfg.sensor_timeout_periods {
            Some(StopReason::SensorTimeout { periods: self.missing_periods, bad_frames: self.rep.bad_frames })
        } else if fresh && frame.status & status::SOFT_LIMIT != 0 {
            Some(StopReason::SoftLimit { x_m: obs[0] })
        } else if let Some(cause) = fresh.then(|| self.termination.terminated_by(obs[0], obs[2])).flatten() {
            Some(match cause {
                Cause::Angle => StopReason::AngleOutOfRange { theta_rad: obs[2], range_rad: self.termination.max_angle_rad },
                _ => StopReason::SoftLimit { x_m: obs[0] },
            })
        } else if fresh && frame.status & status::FAULT != 0 && frame.fault != FaultCode::Watchdog {
            Some(StopReason::RigFault { code: frame.fault, status: frame.status })
        } else if cyc.t_s >= self.cfg.seconds - 0.5 * self.period_s {
            Some(StopReason::Completed)
        } else {
            None
        }
    }

    /// Asks the policy (a stale cycle holds the last command: zero-order
    /// hold until the timeout) and sends the command. Returns the coded
    /// command, its sequence number and whether the policy answered late.
    fn act_and_send(&mut self, policy: &mut dyn Policy, cyc: &Cycle) -> Result<((i32, f64), u32, bool), StopReason> {
        let mut late = false;
        if cyc.n_fresh > 0 {
            self.command = policy.act_at(&self.sampler.last_obs, cyc.t_s);
            late = policy.answer_was_late();
        }
        if !self.command.is_finite() {
            return Err(StopReason::PolicyFailed { value: self.command });
        }
        let sent = self.coding.encode(self.command);
        let msg = Message::Command(CommandFrame { set_point_code: sent.0, enable: true, sensor_seq: self.sampler.last_seq.unwrap_or(0) });
        match self.link.send(msg) {
            Ok(seq) => Ok((sent, seq, late)),
            Err(e) => Err(StopReason::Link(e.to_string())),
        }
    }

    /// Counts a missed deadline (command out late, or a late answer);
    /// returns the cycle's compute time, us.
    fn account_deadline(&mut self, cyc: &Cycle, policy_late: bool, fl: &mut u8) -> f64 {
        let done = self.clock.now();
        let compute_us = secs_between(done, cyc.wake) * 1e6;
        self.rep.compute.push(compute_us);
        self.win_comp = self.win_comp.max(compute_us);
        if policy_late || done > cyc.scheduled + self.deadline {
            *fl |= flags::MISSED;
            self.rep.deadline_misses += 1;
            self.misses_in_a_row += 1;
        } else {
            self.misses_in_a_row = 0;
        }
        compute_us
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

    /// On to the next deadline. Woke a whole period late or more: skip the
    /// deadlines already past (no burst of catch-up cycles), each counted as missed.
    fn next_cycle(&mut self) {
        self.k += 1;
        self.cycle += 1;
        let now = self.clock.now();
        let period = Duration::from_secs_f64(self.period_s);
        let next = self.anchor + period * self.k as u32;
        if now > next + period {
            let behind = (secs_between(now, next) / self.period_s).floor() as u64;
            self.k += behind;
            self.rep.deadline_misses += behind;
            self.misses_in_a_row += behind as u32;
        }
    }
}

/// The fresh sensor frames (newer than `last_seq`) among those received,
/// in sample order, each once: what the host acts on. Shared by the host
/// loop and the start-up, so that both read a duplicated or reordered
/// frame the same way.
pub fn select_fresh(got: &[(Frame, Duration)], last_seq: Option<u32>) -> Vec<(SensorFrame, u32, u64, Duration)> {
    let mut fresh: Vec<_> = got
        .iter()
        .filter_map(|(f, at)| match f.msg {
            Message::Sensor(s) if last_seq.is_none_or(|l| seq_after(f.seq, l)) => Some((s, f.seq, f.time_us, *at)),
            _ => None,
        })
        .collect();
    fresh.sort_by_key(|(_, seq, _, _)| *seq);
    fresh.dedup_by_key(|(_, seq, _, _)| *seq);
    fresh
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

/// Whether sequence number `a` comes after `b` (wrapping).
fn seq_after(a: u32, b: u32) -> bool {
    let d = a.wrapping_sub(b);
    d != 0 && d < u32::MAX / 2
}


#[allow(clippy::too_many_arguments)]
fn record(
    cycle: u64,
    t_s: f64,
    fl: u8,
    s: &Sampler,
    set_point_code: i32,
    command: f64,
    command_seq: u32,
    period_error_us: f64,
    compute_us: f64,
    frame_age_us: f32,
) -> Record {
    let f = &s.last_frame;
    Record {
        cycle,
        t_s,
        flags: fl,
        sensor_seq: s.last_seq.unwrap_or(0),
        rig_time_us: s.last_rig_time_us,
        encoder_counts: f.encoder_counts,
        adc_code: f.adc_angle_code,
        amp_readback_code: f.amp_readback_code,
        latched_set_point_code: f.latched_set_point_code,
        latched_command_seq: f.command_seq,
        status: f.status,
        fault: f.fault.to_u8(),
        obs: s.last_obs,
        command,
        set_point_code,
        command_seq,
        period_error_us: period_error_us as f32,
        compute_us: compute_us as f32,
        frame_age_us,
    }
}

/// Log metadata for a run.
pub fn run_meta(model: &Model, policy: &dyn Policy, rig: &str, profile_name: &str, cfg: &HostConfig) -> crate::log::Meta {
    let coding = AmpCoding::from_model(model).ok();
    let mut m = crate::log::Meta::new();
    m.insert("format".into(), "cartpend rig log v1".into());
    m.insert("policy".into(), policy.name());
    m.insert("rig".into(), rig.into());
    m.insert("profile".into(), profile_name.into());
    m.insert("actuation".into(), format!("{:?}", model.actuation).to_lowercase());
    m.insert("period_s".into(), model.period_s.to_string());
    m.insert("amp_units_per_code".into(), coding.map_or(f64::NAN, |c| c.units_per_code).to_string());
    m.insert("amp_limit".into(), model.amp.limit.to_string());
    m.insert("encoder_m_per_count".into(), model.sensors.encoder_m_per_count.to_string());
    m.insert("adc_lsb_v".into(), model.sensors.adc_lsb_v.to_string());
    m.insert("pot_rad_per_v".into(), model.sensors.pot_rad_per_v.to_string());
    m.insert("encoder_zero_counts".into(), cfg.calibration.encoder_zero_counts.to_string());
    m.insert("angle_offset_rad".into(), cfg.calibration.angle_offset_rad.to_string());
    m.insert("seconds".into(), cfg.seconds.to_string());
    m
}
