//! The one error type of `sysid`: a log that cannot be used, a profile the
//! simulator refuses, a bad option value, or output that could not be
//! written. Each names what to fix; the command line prints it.

use thiserror::Error;

use crate::data::DataError;

#[derive(Debug, Error)]
pub enum Error {
    /// The log cannot be read or replayed (a row, a column, a gap).
    #[error(transparent)]
    Data(#[from] DataError),
    /// A profile value the simulator refuses (a fitted value out of range,
    /// breakaway below Coulomb).
    #[error(transparent)]
    Config(#[from] env_core::ConfigError),
    /// A step the simulator refuses (a non-finite command in the log).
    #[error(transparent)]
    Step(#[from] env_core::StepError),
    /// A value given on the command line or in a spec string: `field` says
    /// which (`--repair`, `--hide coulomb:coulomb_n=8`), `message` what is allowed.
    #[error("{field}: {message}")]
    Option { field: String, message: String },
    /// The report, a plot or a CSV could not be written: what was being
    /// written, and the reason.
    #[error("{context}: {message}")]
    Output { context: String, message: String },
}

impl Error {
    pub fn option(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Option { field: field.into(), message: message.into() }
    }

    /// `map_err(Error::output("plot fit.png"))`
    pub fn output<E: std::fmt::Display>(context: impl Into<String>) -> impl FnOnce(E) -> Error {
        let context = context.into();
        move |e| Error::Output { context, message: e.to_string() }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
