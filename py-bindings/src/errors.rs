//! The one bridge from the Rust crates' errors to Python exceptions
//! (tokenizers' `bindings/python/src/error.rs` is the model).
//!
//! Every binding turns a core error into a `PyErr` here, with
//! `.map_err(to_py)`, so the mapping is written once:
//!
//! | Rust | Python |
//! |---|---|
//! | `env_core::ConfigError`, `rig::Error::{Config, Unsupported, Policy}` | `ValueError` |
//! | `env_core::StepError::BadIndex` | `IndexError` |
//! | other `env_core::StepError` (NaN action, wrong length, divergence) | `ValueError` |
//! | `rig::Error::Link` | `ConnectionError` |
//! | `rig::Error::Io` | `OSError` |
//! | the rest of `rig::Error` (log, start-up, system) | `RuntimeError` |
//!
//! The message is the Rust error's `Display`: it names the field and what is
//! allowed, so Python adds nothing.

use pyo3::exceptions::{PyConnectionError, PyIndexError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

/// A Rust error that has one Python exception class.
pub(crate) trait ToPyErr {
    fn to_py_err(self) -> PyErr;
}

/// `.map_err(to_py)` for any error of the crates.
pub(crate) fn to_py<E: ToPyErr>(e: E) -> PyErr {
    e.to_py_err()
}

impl ToPyErr for env_core::ConfigError {
    fn to_py_err(self) -> PyErr {
        PyValueError::new_err(self.to_string())
    }
}

impl ToPyErr for env_core::StepError {
    fn to_py_err(self) -> PyErr {
        match self {
            env_core::StepError::BadIndex { .. } => PyIndexError::new_err(self.to_string()),
            _ => PyValueError::new_err(self.to_string()),
        }
    }
}

impl ToPyErr for env_core::Error {
    fn to_py_err(self) -> PyErr {
        match self {
            env_core::Error::Config(e) => e.to_py_err(),
            env_core::Error::Step(e) => e.to_py_err(),
        }
    }
}

impl ToPyErr for rig::Error {
    fn to_py_err(self) -> PyErr {
        let msg = self.to_string();
        match self {
            rig::Error::Config { .. } | rig::Error::Unsupported(_) | rig::Error::Policy(_) => PyValueError::new_err(msg),
            rig::Error::Simulator(e) => e.to_py_err(),
            rig::Error::Link(_) => PyConnectionError::new_err(msg),
            rig::Error::Io { .. } => PyOSError::new_err(msg),
            _ => PyRuntimeError::new_err(msg),
        }
    }
}
