//! Errors that name the offending field and what would have been allowed.
//!
//! Every configuration problem becomes a [`ConfigError`] carrying the dotted
//! path of the field (`effects.coulomb.coulomb_n`) so that a Python user sees
//! exactly which key to fix, never a panic.

use std::fmt;

/// A bad profile, scenario or argument: which field, and what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `rig.cart_mass_kg`.
    pub field: String,
    /// What is wrong and what is allowed, e.g. `must be in [0, 100] kg, got -1`.
    pub message: String,
}

impl ConfigError {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self { field: field.into(), message: message.into() }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

impl std::error::Error for ConfigError {}

/// A bad input at step time (wrong length, NaN command).
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// The action slice does not hold one command per environment.
    WrongLength { expected: usize, got: usize },
    /// A command is NaN or infinite.
    NonFinite { index: usize, value: f64 },
    /// An environment index outside the batch.
    BadIndex { index: usize, len: usize },
    /// A state or kick value (not an action) is NaN or infinite: `field`
    /// names it, so the message does not send the user to the actions.
    NonFiniteValue { field: &'static str, value: f64 },
    /// A state or kick value outside `[-limit, limit]` (`unit`): a kick of
    /// 1e308 rad/s is no tap, and the divergence it caused blamed the profile.
    OutOfRange { field: &'static str, value: f64, limit: f64, unit: &'static str },
    /// The integration of environment `env` diverged: the profile's values
    /// make it unstable at this substep. Reported instead of a NaN observation.
    Diverged { env: usize, state: [f64; 4], steps: u64 },
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StepError::WrongLength { expected, got } => {
                write!(f, "action: expected {expected} commands (one per environment), got {got}")
            }
            StepError::NonFinite { index, value } => {
                write!(f, "action[{index}]: must be a finite number, got {value}")
            }
            StepError::BadIndex { index, len } => {
                write!(f, "env index {index}: must be in [0, {len})")
            }
            StepError::NonFiniteValue { field, value } => {
                write!(f, "{field}: must be a finite number, got {value}")
            }
            StepError::OutOfRange { field, value, limit, unit } => {
                write!(f, "{field}: must be in [-{limit}, {limit}] {unit}, got {}", shown(*value))
            }
            StepError::Diverged { env, state, steps } => write!(
                f,
                "env {env}: the simulation diverged (state {state:?} after {steps} steps): the profile's values (or a state \
                 set far out of range) make the integration unstable; use more rig.substeps or a shorter \
                 rig.control_period_s, and reset the environment"
            ),
        }
    }
}

impl std::error::Error for StepError {}

/// Every error of env-core: a bad configuration, or a bad input or
/// divergence at step time. The bindings map it to Python exceptions in one
/// place (`py-bindings/src/errors.rs`).
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    Config(ConfigError),
    Step(StepError),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Config(e) => e.fmt(f),
            Error::Step(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for Error {}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

impl From<StepError> for Error {
    fn from(e: StepError) -> Self {
        Error::Step(e)
    }
}

/// A value as an error message prints it: 1e308 as 1e308, not as its 309 digits.
pub(crate) fn shown(value: f64) -> String {
    if value.abs() >= 1e9 {
        format!("{value:e}")
    } else {
        value.to_string()
    }
}
