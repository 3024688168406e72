//! The host loop's configuration: its run length, timeouts, deadlines and
//! bounds, each checked with its field named.

use env_core::Model;

use crate::check::{above, count, int_within, within, MAX_MISSES, MAX_SECONDS};
use crate::convert::Calibration;
use crate::error::{Error, Result};
use crate::model::{check_model, host_soft_limit_m};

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

    /// The longest command round trip a run allows, s: the sensor timeout
    /// plus one period (a command may take as long to reach the motor as a
    /// reading may to reach the host, and the rig latches at its next tick).
    pub fn round_trip_bound_s(&self, model: &Model) -> f64 {
        (self.sensor_timeout_periods as f64 + 1.0) * model.period_s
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
    pub fn validate(&self, model: &Model) -> Result<()> {
        check_model(model)?;
        above("seconds", self.seconds, 0.0, MAX_SECONDS, "s")?;
        count("sensor_timeout_periods", self.sensor_timeout_periods as u64, 1, 100_000)?;
        count("max_misses (max_consecutive_misses)", self.max_consecutive_misses as u64, 0, MAX_MISSES)?;
        // The wire's encoder field is an i32: a zero beyond it is never read.
        int_within("encoder_zero (calibration.encoder_zero_counts)", self.calibration.encoder_zero_counts, i32::MIN as i64, i32::MAX as i64, "counts")?;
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

/// The policy's operating range: NaN would turn the angle stop off.
pub fn check_range(range_rad: f64) -> Result<f64> {
    if range_rad > 0.0 {
        Ok(range_rad)
    } else {
        Err(Error::config("operating range (angle range)", format!("must be a number > 0 rad (inf: no angle stop), got {range_rad}")))
    }
}
