//! The safety checks of one cycle, most urgent first: what stops a run.

use std::sync::atomic::{AtomicBool, Ordering};

use env_core::{Cause, Termination};

use crate::host::config::HostConfig;
use crate::host::stop::StopReason;
use crate::link::frames::{status, FaultCode, SensorFrame};

/// What a cycle's checks look at.
pub struct Reading {
    pub obs: [f64; 4],
    pub frame: SensorFrame,
    /// The cycle received a fresh sample (the others hold the last one).
    pub fresh: bool,
    /// Periods in a row without a fresh sample.
    pub missing_periods: u32,
    pub bad_frames: u64,
    /// Unauthentic frames since the last fresh reading.
    pub rejected_frames: u64,
    /// The cycle's run time, s.
    pub t_s: f64,
}

/// The checks and their bounds.
pub struct Safety {
    sensor_timeout_periods: u32,
    max_angle_step_rad: f64,
    max_position_step_m: f64,
    seconds: f64,
    period_s: f64,
    /// The task spec's termination, applied to the measured values: the
    /// policy's operating range and the host's soft limit.
    termination: Termination,
}

impl Safety {
    pub fn new(cfg: &HostConfig, range_rad: f64, period_s: f64) -> Safety {
        Safety {
            sensor_timeout_periods: cfg.sensor_timeout_periods,
            max_angle_step_rad: cfg.max_angle_step_rad,
            max_position_step_m: cfg.max_position_step_m,
            seconds: cfg.seconds,
            period_s,
            termination: Termination { max_angle_rad: range_rad, x_limit_m: cfg.soft_limit_m, max_steps: u64::MAX },
        }
    }

    /// A jump of a reading no physical motion can make in `gap` periods.
    pub fn spike(&self, prev: &[f64; 4], obs: &[f64; 4], gap: u32) -> Option<StopReason> {
        let dth = env_core::sensors::wrap_angle(obs[2] - prev[2]).abs();
        let dx = (obs[0] - prev[0]).abs();
        if dth > self.max_angle_step_rad * gap as f64 {
            Some(StopReason::SensorSpike { what: "angle (rad)", step: dth, limit: self.max_angle_step_rad })
        } else if dx > self.max_position_step_m * gap as f64 {
            Some(StopReason::SensorSpike { what: "cart position (m)", step: dx, limit: self.max_position_step_m })
        } else {
            None
        }
    }

    /// The cycle's checks, most urgent first.
    pub fn check(&self, r: &Reading, stop: &AtomicBool) -> Option<StopReason> {
        let (obs, frame, fresh) = (r.obs, r.frame, r.fresh);
        if stop.load(Ordering::Relaxed) {
            Some(StopReason::UserStop)
        } else if r.missing_periods >= self.sensor_timeout_periods {
            Some(match r.rejected_frames {
                0 => StopReason::SensorTimeout { periods: r.missing_periods, bad_frames: r.bad_frames },
                n => StopReason::Unauthenticated { periods: r.missing_periods, rejected: n },
            })
        } else if fresh && frame.status & status::SOFT_LIMIT != 0 {
            Some(StopReason::SoftLimit { x_m: obs[0] })
        } else if let Some(cause) = fresh.then(|| self.termination.terminated_by(obs[0], obs[2])).flatten() {
            Some(match cause {
                Cause::Angle => StopReason::AngleOutOfRange { theta_rad: obs[2], range_rad: self.termination.max_angle_rad },
                _ => StopReason::SoftLimit { x_m: obs[0] },
            })
        } else if fresh && frame.status & status::FAULT != 0 && frame.fault != FaultCode::Watchdog {
            Some(StopReason::RigFault { code: frame.fault, status: frame.status })
        } else if r.t_s >= self.seconds - 0.5 * self.period_s {
            Some(StopReason::Completed)
        } else {
            None
        }
    }
}
