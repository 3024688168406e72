//! What a run did, with its timing, and the live status line.

use std::fmt;

use crate::host::stop::StopReason;
use crate::timing::Samples;

/// What a run did, with its timing.
#[derive(Debug, Clone, Default)]
pub struct RunReport {
    pub reason: Option<StopReason>,
    pub cycles: u64,
    pub frames_received: u64,
    /// Sensor sequence numbers never seen.
    pub frames_lost: u64,
    pub bad_frames: u64,
    /// Frames that did not authenticate (unsigned, or a wrong MAC): an
    /// impostor, a flood, or a rig with another key.
    pub rejected_frames: u64,
    pub deadline_misses: u64,
    /// Wake-up minus scheduled start, us, per cycle.
    pub period_error: Samples,
    /// Wake-up to command sent, us, per cycle.
    pub compute: Samples,
    pub max_abs_x_m: f64,
    pub max_abs_theta_rad: f64,
    /// Sensor frames that showed the rig's watchdog holding the output at zero.
    pub rig_watchdog_frames: u64,
    /// The longest command round trip seen (from the rig's echo), us.
    pub max_round_trip_us: f64,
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
