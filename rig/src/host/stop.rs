//! Why a run ended: the stop report. Every reason but `Completed` is a
//! safety stop; its text is what the user reads.

use std::fmt;

use crate::link::frames::FaultCode;

/// Why a run ended. Every reason but `Completed` is a safety stop.
#[derive(Debug, Clone, PartialEq)]
pub enum StopReason {
    Completed,
    SoftLimit { x_m: f64 },
    AngleOutOfRange { theta_rad: f64, range_rad: f64 },
    SensorTimeout { periods: u32, bad_frames: u64 },
    /// No valid sensor frame while the link's guard turned frames away:
    /// the link is flooded, or an impostor (or a rig with another key)
    /// speaks on it.
    Unauthenticated { periods: u32, rejected: u64 },
    SensorSpike { what: &'static str, step: f64, limit: f64 },
    DeadlineMisses { in_a_row: u32 },
    /// The rig latched a command this long after the sample it answered
    /// (the host's own time excluded): a slow or delayed link.
    CommandRoundTrip { round_trip_s: f64, bound_s: f64 },
    RigFault { code: FaultCode, status: u16 },
    UserStop,
    PolicyFailed { value: f64 },
    Link(String),
    /// The log could not be written (disk full, I/O error): a run is not
    /// driven on unrecorded.
    LogFailed(String),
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
            StopReason::Unauthenticated { periods, rejected } => write!(
                f,
                "stopped: no valid sensor frame for {periods} periods, and {rejected} unauthenticated frames arrived (link flooded, an impostor, or a rig with another key)"
            ),
            StopReason::SensorSpike { what, step, limit } => {
                write!(f, "stopped: sensor spike: {what} jumped by {step:.3} in one period (limit {limit:.3})")
            }
            StopReason::DeadlineMisses { in_a_row } => write!(f, "stopped: {in_a_row} deadlines missed in a row"),
            StopReason::CommandRoundTrip { round_trip_s, bound_s } => write!(
                f,
                "stopped: command round trip {:.1} ms (the rig latched the command that long after the sample it answered, \
                 the host's own time left out: a slow or delayed link), bound {:.1} ms (the sensor timeout plus a period)",
                round_trip_s * 1e3,
                bound_s * 1e3
            ),
            StopReason::RigFault { code, status } => {
                write!(f, "stopped: the rig reports fault {code:?} (status 0x{status:04x})")
            }
            StopReason::UserStop => write!(f, "stopped by the user (Ctrl-C or a stop signal: SIGTERM, SIGHUP, SIGQUIT, ...)"),
            StopReason::PolicyFailed { value } => write!(f, "stopped: the policy returned {value}"),
            StopReason::Link(e) => write!(f, "stopped: link error: {e}"),
            StopReason::LogFailed(e) => write!(f, "stopped: the log cannot be written: {e}"),
        }
    }
}
