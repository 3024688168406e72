//! The rig crate's one error type.
//!
//! Every fallible function of the crate returns [`Result`]. The variants say
//! *what kind* of failure it is, so that a caller can act on it without
//! reading the text (the Python bindings raise `ValueError` for a
//! [`Error::Config`], `RuntimeError` for a call the session cannot take);
//! the text is for people, and is exactly what the crate always printed: the
//! tests, the CLI's users and the Python tests match on it.
//!
//! A few `String`s stay on purpose: `StopReason::Link` and
//! `Event::Failed` are values of reports and events (they are `Clone`, an
//! I/O error is not), and [`StartupError`] keeps its own variants with the
//! detail as text. Both error types live here, at the bottom of the crate,
//! so that every layer can return them without importing another layer.

use std::io;

use crate::stage::Stage;

/// Why a rig operation failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A value the caller gave is malformed or out of range: a command-line
    /// option, a profile field, a key of a `sim://` address, a field of a
    /// policy file, a command. `field` says where it is (an option name, a
    /// dotted path, `KEY=VALUE`), `message` what is allowed, so the caller
    /// knows what to fix. env-core's [`env_core::ConfigError`] (a profile
    /// the simulator refuses) is the same pair and converts into this one.
    #[error("{field}: {message}")]
    Config { field: String, message: String },

    /// What was asked for cannot be done on a rig although no single value
    /// is out of range: the profile lacks an effect a rig needs (encoder and
    /// ADC quantization, saturation, the command delay) or has a drive the
    /// rig does not take, or the command line names no transport. There is
    /// no one field to name, so the message says what is needed.
    #[error("{0}")]
    Unsupported(String),

    /// The rig cannot be reached or stopped answering: a socket or serial
    /// call failed, or no sensor frame came. Unlike a bad value this may go
    /// away by itself (a rig powered up late, a cable plugged in), so a
    /// caller may retry.
    #[error("{0}")]
    Link(String),

    /// A file could not be created, read or written (a run log, a policy
    /// file, the log directory, a CSV export): what was being done, and the
    /// operating system's reason.
    #[error("{context}: {source}")]
    Io {
        context: String,
        #[source]
        source: io::Error,
    },

    /// A run log that is not one, is damaged beyond the per-record recovery
    /// (its header), or lacks the metadata an export needs.
    #[error("{0}")]
    Log(String),

    /// No policy could be had: an unknown policy name, a file that is not
    /// a policy file (not JSON, not the exported schema), or one that does
    /// not fit the rig it is loaded for. A bad value in a policy file that
    /// names its field is a [`Error::Config`].
    #[error("{0}")]
    Policy(String),

    /// The start-up sequence (sensor and sign checks, homing, re-zero)
    /// refused to hand the rig over; the motor has been zeroed.
    #[error(transparent)]
    Startup(#[from] StartupError),

    /// env-core's simulator refused a step or a state of the virtual rig's
    /// physics (a non-finite value): the virtual rig stops.
    #[error(transparent)]
    Simulator(#[from] env_core::StepError),

    /// A call the session's state does not allow: a command with no
    /// observation waiting, an event with no episode running. The order of
    /// the caller's calls is wrong, not a value.
    #[error("{0}")]
    Session(String),

    /// The machine, not the input: the operating system refused something
    /// the rig needs of it (real-time scheduling, a thread, a signal
    /// handler, the parent-death signal), or a thread of the rig panicked.
    #[error("{0}")]
    System(String),
}

/// Why start-up stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum StartupError {
    Timeout { stage: Stage, seconds: f64 },
    EncoderReversed { counts: i64 },
    PotentiometerReversed { delta_rad: f64 },
    NoMotion { counts: i64 },
    HomingSpan { measured_m: f64, expected_m: f64 },
    /// The sign check found the cart beyond a soft-limit switch (motor cut).
    BeyondSwitch,
    SensorFault(String),
    /// The configuration cannot work on this rig (named field, range).
    Config(String),
    Stopped,
    Link(String),
}

impl std::fmt::Display for StartupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StartupError::Timeout { stage, seconds } => write!(f, "start-up: stage {stage:?} did not finish within {seconds} s"),
            StartupError::EncoderReversed { counts } => {
                write!(f, "start-up: encoder reversed: a positive current moved it {counts} counts")
            }
            StartupError::PotentiometerReversed { delta_rad } => write!(
                f,
                "start-up: potentiometer reversed: pushing the cart moved the hanging pendulum by {delta_rad:+.4} rad, against the model"
            ),
            StartupError::NoMotion { counts } => {
                write!(f, "start-up: the cart did not move under the probe current ({counts} counts): motor or amplifier off?")
            }
            StartupError::HomingSpan { measured_m, expected_m } => write!(
                f,
                "start-up: homing: the soft-limit switches are {measured_m:.4} m apart by the encoder, \
                 the profile says {expected_m:.4} m: wrong encoder scale (encoder_m_per_count) or a misplaced switch"
            ),
            StartupError::BeyondSwitch => write!(
                f,
                "start-up: the cart stands beyond a soft-limit switch, where the motor is cut: \
                 push it back inside the +-0.5 m marks and start again"
            ),
            StartupError::SensorFault(s) => write!(f, "start-up: sensor check failed: {s}"),
            StartupError::Config(s) => write!(f, "start-up: {s}"),
            StartupError::Stopped => write!(f, "start-up stopped by the user (Ctrl-C or a stop signal: SIGTERM, SIGHUP, SIGQUIT, ...)"),
            StartupError::Link(e) => write!(f, "start-up: link error: {e}"),
        }
    }
}

impl std::error::Error for StartupError {}

/// The rig crate's result.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// A [`Error::Config`]: `field` and what is wrong with it.
    pub fn config(field: impl Into<String>, message: impl Into<String>) -> Error {
        Error::Config { field: field.into(), message: message.into() }
    }

    /// An [`Error::Io`]: what was being done, and the OS error.
    pub fn io(context: impl Into<String>, source: io::Error) -> Error {
        Error::Io { context: context.into(), source }
    }
}

/// env-core's configuration error is a field and a message: the same pair
/// as [`Error::Config`], and the same text.
impl From<env_core::ConfigError> for Error {
    fn from(e: env_core::ConfigError) -> Error {
        Error::Config { field: e.field, message: e.message }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_text_is_the_old_text() {
        assert_eq!(Error::config("seconds", "must be > 0, got -1").to_string(), "seconds: must be > 0, got -1");
        let e: Error = env_core::ConfigError::new("rig.cart_mass_kg", "must be in [0, 100] kg, got -1").into();
        assert_eq!(e.to_string(), "rig.cart_mass_kg: must be in [0, 100] kg, got -1");
        assert!(matches!(e, Error::Config { .. }));
        let e = Error::io("cannot read log /x", io::Error::new(io::ErrorKind::NotFound, "gone"));
        assert_eq!(e.to_string(), "cannot read log /x: gone");
        assert!(std::error::Error::source(&e).is_some());
        let e: Error = env_core::StepError::NonFinite { index: 0, value: f64::NAN }.into();
        assert_eq!(e.to_string(), "action[0]: must be a finite number, got NaN");
    }

    #[test]
    fn it_crosses_threads() {
        fn send_sync<T: Send + Sync + 'static>() {}
        send_sync::<Error>();
    }
}
