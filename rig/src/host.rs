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
use std::time::{Duration, Instant};

use env_core::Model;

use crate::convert::{AmpCoding, Calibration, RawToObservation};
use crate::log::{flags, LogWriter, Record};
use crate::policy::Policy;
use crate::protocol::{status, CommandFrame, FaultCode, Frame, Message, SensorFrame};
use crate::timing::{Samples, SPIN_MARGIN};
use crate::transport::Link;

#[derive(Debug, Clone, PartialEq)]
pub struct HostConfig {
    /// Run length, s.
    pub seconds: f64,
    /// Stop when no sensor frame came for this many periods.
    pub sensor_timeout_periods: u32,
    /// Stop when more deadlines than this are missed in a row.
    pub max_consecutive_misses: u32,
    /// A cycle misses its deadline when its command leaves later than this
    /// after the cycle's scheduled start, s.
    pub deadline_s: f64,
    /// Stop when |x| reaches this, m (the rig's soft-limit switch).
    pub soft_limit_m: f64,
    /// A jump of the angle reading larger than this in one period is a
    /// sensor fault (60 rad/s is beyond what the pendulum can do), rad.
    pub max_angle_step_rad: f64,
    /// Same for the cart position, m.
    pub max_position_step_m: f64,
    /// How far behind the rig's sample tick the host cycle runs, s.
    pub wake_offset_s: f64,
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
            deadline_s: 0.0025,
            soft_limit_m: 0.5,
            max_angle_step_rad: 0.3,
            max_position_step_m: 0.05,
            wake_offset_s: 0.001,
            connect_timeout_s: 2.0,
            calibration: Calibration::default(),
            status_interval_s: 0.0,
            realtime_priority: 80,
        }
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
const STOP_REPEATS: usize = 3;

/// Waits until `deadline`: sleeps until `spin_from`, then spins, polling
/// the link, so that frames arriving in the spin get exact arrival times.
fn wait_polling(
    link: &mut Link,
    spin_from: Instant,
    deadline: Instant,
    got: &mut Vec<(Frame, Instant)>,
    scratch: &mut Vec<Frame>,
) -> Result<Option<Instant>, String> {
    let now = Instant::now();
    if spin_from > now {
        std::thread::sleep(spin_from - now);
    }
    // If this thread woke late, frames found by the first poll arrived at
    // some unknown time before it: their arrival times are not usable.
    let mut blind = None;
    let mut first = true;
    loop {
        scratch.clear();
        link.poll(scratch).map_err(|e| e.to_string())?;
        let t = Instant::now();
        if first && t > spin_from + Duration::from_micros(200) {
            blind = Some(t);
        }
        first = false;
        got.extend(scratch.drain(..).map(|f| (f, t)));
        if t >= deadline {
            return Ok(blind);
        }
        std::hint::spin_loop();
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

/// Runs `policy` on the rig behind `link` for `cfg.seconds`, or until a
/// safety stop. Returns the report; `Err` only if the run could not start.
pub fn run(
    link: &mut Link,
    model: &Model,
    policy: &mut dyn Policy,
    cfg: &HostConfig,
    mut log: Option<&mut LogWriter>,
    stop: &AtomicBool,
    on_status: &mut dyn FnMut(&LiveStatus),
) -> Result<RunReport, String> {
    let coding = AmpCoding::from_model(model)?;
    let period_s = model.period_s;
    let period = Duration::from_secs_f64(period_s);
    let range = policy.operating_range_rad();
    let mut sampler = Sampler {
        convert: RawToObservation::new(model, cfg.calibration)?,
        last_seq: None,
        last_obs: [0.0; 4],
        last_frame: SensorFrame {
            encoder_counts: 0,
            adc_angle_code: 0,
            amp_readback_code: 0,
            latched_set_point_code: 0,
            command_seq: 0,
            status: 0,
            fault: FaultCode::None,
        },
        last_rig_time_us: 0,
    };

    if cfg.realtime_priority > 0 {
        if let Err(e) = crate::timing::make_realtime(cfg.realtime_priority) {
            eprintln!("warning: {e}");
        }
    }
    // Say hello until the rig streams.
    let connect_end = Instant::now() + Duration::from_secs_f64(cfg.connect_timeout_s);
    let first_arrival = loop {
        link.send(Message::Heartbeat).map_err(|e| format!("cannot reach the rig at {}: {e}", link.transport.describe()))?;
        let wait = Duration::from_millis(50).min(connect_end.saturating_duration_since(Instant::now()));
        if let Some(f) = link.wait_for(wait, |f| matches!(f.msg, Message::Sensor(_))).map_err(|e| e.to_string())? {
            break (f, Instant::now());
        }
        if Instant::now() >= connect_end {
            return Err(format!(
                "the rig at {} sent no sensor frame within {:.1} s",
                link.transport.describe(),
                cfg.connect_timeout_s
            ));
        }
    };
    policy.reset();

    let mut rep = RunReport::default();
    let wake_offset = Duration::from_secs_f64(cfg.wake_offset_s);
    let (first_frame, first_arrival) = first_arrival;
    let mut anchor = first_arrival + wake_offset;
    let mut got: Vec<(Frame, Instant)> = Vec::with_capacity(16);
    let mut scratch = Vec::with_capacity(16);
    let mut missing_periods = 0u32;
    let mut misses_in_a_row = 0u32;
    let mut command = 0.0;
    let mut next_status_s = cfg.status_interval_s;
    let (mut win_err, mut win_comp) = (0.0f64, 0.0f64);
    let bad_at_start = link.decoder.bad_frames;
    // k indexes the schedule (deadlines); `cycle` counts the cycles run.
    let mut k: u64 = 0;
    let mut cycle: u64 = 0;
    let reason = loop {
        let scheduled = anchor + period * k as u32;
        got.clear();
        if k == 0 {
            // The frame that answered the hello is the first sample of the run.
            got.push((first_frame, first_arrival));
        }
        // Spin from shortly before the frame is due, to time its arrival.
        let spin_from = scheduled.checked_sub(wake_offset + SPIN_MARGIN).unwrap_or(scheduled);
        let blind = match wait_polling(link, spin_from, scheduled, &mut got, &mut scratch) {
            Ok(b) => b,
            Err(e) => break StopReason::Link(e),
        };
        let wake = Instant::now();
        let period_error_us = (wake - scheduled).as_secs_f64() * 1e6;
        rep.period_error.push(period_error_us);
        win_err = win_err.max(period_error_us);
        let t_s = k as f64 * period_s;

        // Fresh sensor frames in sample order; the older ones are logged but not acted on.
        let mut fresh: Vec<(SensorFrame, u32, u64, Instant)> = got
            .iter()
            .filter_map(|(f, at)| match f.msg {
                Message::Sensor(s) if sampler.last_seq.is_none_or(|l| seq_after(f.seq, l)) => Some((s, f.seq, f.time_us, *at)),
                _ => None,
            })
            .collect();
        fresh.sort_by_key(|(_, seq, _, _)| *seq);
        fresh.dedup_by_key(|(_, seq, _, _)| *seq);
        let mut stop_reason: Option<StopReason> = None;
        let n_fresh = fresh.len();
        let mut frame_age_us = f32::NAN;
        for (i, (s, seq, rig_us, at)) in fresh.iter().enumerate() {
            let gap = sampler.last_seq.map_or(1, |l| seq.wrapping_sub(l));
            rep.frames_lost += gap.saturating_sub(1) as u64;
            rep.frames_received += 1;
            let prev_obs = sampler.last_obs;
            let first = sampler.last_seq.is_none();
            let obs = sampler.convert.observe(s.encoder_counts as i64, s.adc_angle_code as i64, gap);
            sampler.last_seq = Some(*seq);
            sampler.last_obs = obs;
            sampler.last_frame = *s;
            sampler.last_rig_time_us = *rig_us;
            if !first && stop_reason.is_none() {
                let dth = env_core::sensors::wrap_angle(obs[2] - prev_obs[2]).abs();
                let dx = (obs[0] - prev_obs[0]).abs();
                if dth > cfg.max_angle_step_rad * gap as f64 {
                    stop_reason = Some(StopReason::SensorSpike { what: "angle (rad)", step: dth, limit: cfg.max_angle_step_rad });
                } else if dx > cfg.max_position_step_m * gap as f64 {
                    stop_reason = Some(StopReason::SensorSpike { what: "cart position (m)", step: dx, limit: cfg.max_position_step_m });
                }
            }
            // The phase lock: keep the frames arriving `wake_offset` before the cycle.
            // Positive when the frame came earlier than the schedule expects.
            let expected = scheduled.checked_sub(wake_offset).unwrap_or(scheduled);
            let phase_s = expected.saturating_duration_since(*at).as_secs_f64() - at.saturating_duration_since(expected).as_secs_f64();
            let timed = k > 0 && blind.is_none_or(|b| *at > b);
            if i + 1 == n_fresh {
                frame_age_us = (wake - *at).as_secs_f64() as f32 * 1e6;
                if !timed {
                    // Arrival time unknown (this loop woke late): no phase update.
                } else if phase_s.abs() < 0.25 * period_s {
                    let step = (-0.005 * phase_s).clamp(-20e-6, 20e-6);
                    anchor = shift(anchor, step);
                } else {
                    // Far off (a stall of the rig or of this machine): re-anchor
                    // at once. Periods lost to a late wake-up are missed deadlines.
                    anchor = shift(anchor, -phase_s);
                    if phase_s < 0.0 {
                        let lost = (-phase_s / period_s).floor() as u64;
                        rep.deadline_misses += lost;
                        misses_in_a_row += lost as u32;
                    }
                    rep.resyncs += 1;
                }
            } else if let Some(l) = log.as_deref_mut() {
                // An older frame drained in the same cycle: logged, not acted on.
                l.append(record(cycle, t_s, flags::FRESH, &sampler, &coding, 0, 0.0, 0, 0.0, 0.0, 0.0));
            }
        }
        let obs = sampler.last_obs;
        let frame = sampler.last_frame;
        if n_fresh > 0 && frame.status & status::WATCHDOG != 0 {
            // The rig zeroed the motor after 3 periods without a command; the
            // next command re-enables it. Counted, not a stop by itself: the
            // deadline and angle checks decide whether to go on.
            rep.rig_watchdog_frames += 1;
        }
        if n_fresh == 0 {
            missing_periods += 1;
        } else {
            missing_periods = 0;
            rep.max_abs_x_m = rep.max_abs_x_m.max(obs[0].abs());
            rep.max_abs_theta_rad = rep.max_abs_theta_rad.max(obs[2].abs());
            if t_s >= cfg.seconds - 10.0 {
                rep.max_abs_x_last_10s_m = rep.max_abs_x_last_10s_m.max(obs[0].abs());
            }
        }
        rep.bad_frames = link.decoder.bad_frames - bad_at_start;

        // Safety checks, most urgent first.
        if stop_reason.is_none() {
            stop_reason = if stop.load(Ordering::Relaxed) {
                Some(StopReason::UserStop)
            } else if missing_periods >= cfg.sensor_timeout_periods {
                Some(StopReason::SensorTimeout { periods: missing_periods, bad_frames: rep.bad_frames })
            } else if n_fresh > 0 && (obs[0].abs() >= cfg.soft_limit_m || frame.status & status::SOFT_LIMIT != 0) {
                Some(StopReason::SoftLimit { x_m: obs[0] })
            } else if n_fresh > 0 && obs[2].abs() > range {
                Some(StopReason::AngleOutOfRange { theta_rad: obs[2], range_rad: range })
            } else if n_fresh > 0 && frame.status & status::FAULT != 0 && frame.fault != FaultCode::Watchdog {
                Some(StopReason::RigFault { code: frame.fault, status: frame.status })
            } else if t_s >= cfg.seconds - 0.5 * period_s {
                Some(StopReason::Completed)
            } else {
                None
            }
        }
        let mut fl = flags::CYCLE | if n_fresh > 0 { flags::FRESH } else { 0 };
        let mut sent = (0, 0.0);
        let mut cmd_seq = 0;
        let mut policy_late = false;
        if stop_reason.is_none() {
            // A stale cycle holds the last command (zero-order hold) until the timeout.
            if n_fresh > 0 {
                command = policy.act_at(&obs, t_s);
                policy_late = policy.answer_was_late();
            }
            if !command.is_finite() {
                stop_reason = Some(StopReason::PolicyFailed { value: command });
            } else {
                sent = coding.encode(command);
                let msg = Message::Command(CommandFrame { set_point_code: sent.0, enable: true, sensor_seq: sampler.last_seq.unwrap_or(0) });
                match link.send(msg) {
                    Ok(s) => cmd_seq = s,
                    Err(e) => stop_reason = Some(StopReason::Link(e.to_string())),
                }
            }
        }
        let done = Instant::now();
        let compute_us = (done - wake).as_secs_f64() * 1e6;
        rep.compute.push(compute_us);
        win_comp = win_comp.max(compute_us);
        if policy_late || done > scheduled + Duration::from_secs_f64(cfg.deadline_s) {
            fl |= flags::MISSED;
            rep.deadline_misses += 1;
            misses_in_a_row += 1;
        } else {
            misses_in_a_row = 0;
        }
        if stop_reason.is_none() && misses_in_a_row > cfg.max_consecutive_misses {
            stop_reason = Some(StopReason::DeadlineMisses { in_a_row: misses_in_a_row });
        }
        if let Some(reason) = stop_reason {
            // Zero the command in this very cycle, and disable the motor.
            let stop_cmd = Message::Command(CommandFrame { set_point_code: 0, enable: false, sensor_seq: sampler.last_seq.unwrap_or(0) });
            for _ in 0..STOP_REPEATS {
                if let Ok(s) = link.send(stop_cmd) {
                    cmd_seq = s;
                }
            }
            if let Some(l) = log.as_deref_mut() {
                l.append(record(cycle, t_s, fl | flags::STOP, &sampler, &coding, 0, 0.0, cmd_seq, period_error_us, compute_us, frame_age_us));
            }
            rep.cycles = cycle + 1;
            break reason;
        }
        if let Some(l) = log.as_deref_mut() {
            l.append(record(cycle, t_s, fl, &sampler, &coding, sent.0, sent.1, cmd_seq, period_error_us, compute_us, frame_age_us));
        }
        if cfg.status_interval_s > 0.0 && t_s >= next_status_s {
            next_status_s += cfg.status_interval_s;
            on_status(&LiveStatus {
                t_s,
                x_m: obs[0],
                theta_rad: obs[2],
                command: sent.1,
                max_period_error_us: win_err,
                max_compute_us: win_comp,
                deadline_misses: rep.deadline_misses,
            });
            win_err = 0.0;
            win_comp = 0.0;
        }
        k += 1;
        cycle += 1;
        // Woke a whole period late or more: skip the deadlines already past
        // (no burst of catch-up cycles), each counted as missed.
        let now = Instant::now();
        let next = anchor + period * k as u32;
        if now > next + period {
            let behind = ((now - next).as_secs_f64() / period_s).floor() as u64;
            k += behind;
            rep.deadline_misses += behind;
            misses_in_a_row += behind as u32;
        }
    };
    rep.reason = Some(reason);
    rep.final_obs = sampler.last_obs;
    Ok(rep)
}

/// Whether sequence number `a` comes after `b` (wrapping).
fn seq_after(a: u32, b: u32) -> bool {
    let d = a.wrapping_sub(b);
    d != 0 && d < u32::MAX / 2
}

fn shift(t: Instant, by_s: f64) -> Instant {
    if by_s >= 0.0 {
        t + Duration::from_secs_f64(by_s)
    } else {
        t - Duration::from_secs_f64(-by_s)
    }
}

#[allow(clippy::too_many_arguments)]
fn record(
    cycle: u64,
    t_s: f64,
    fl: u8,
    s: &Sampler,
    _coding: &AmpCoding,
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
