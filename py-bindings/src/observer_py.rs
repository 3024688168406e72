//! `_core.Observer`: env-core's [`Observer`] for callers that have their own
//! readings (the rig env), so that they compute exactly what the simulated
//! batch computes. Conversion only.

use env_core::observation::MAX_HISTORY_LENGTH;
use env_core::{Layout, Model, ObsKind, Observer};
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::to_py;
use crate::profile_py::PyProfile;

/// The observation kind named `observation`, with `history_length` checked
/// (it may arrive negative from Python).
pub(crate) fn parse_kind(observation: &str, history_length: i64) -> PyResult<ObsKind> {
    if observation == "history" && !(1..=MAX_HISTORY_LENGTH as i64).contains(&history_length) {
        return Err(PyValueError::new_err(format!(
            "history_length: must be an int in [1, {MAX_HISTORY_LENGTH}], got {history_length}"
        )));
    }
    ObsKind::parse(observation, history_length.max(1) as usize).map_err(to_py)
}

pub(crate) fn parse_layout(layout: &str) -> PyResult<Layout> {
    Layout::parse(layout).map_err(to_py)
}

fn check_reading(reading: &[f64; 4]) -> PyResult<()> {
    match reading.iter().position(|v| !v.is_finite()) {
        Some(k) => Err(PyValueError::new_err(format!("reading[{k}]: must be a finite number, got {}", reading[k]))),
        None => Ok(()),
    }
}

/// An observer of one rig: fed each period's measured reading
/// `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]` and the command sent (A or
/// V), gives the observation row, exactly as `Batch` computes it.
#[pyclass(name = "Observer", module = "cartpend._core")]
pub(crate) struct PyObserver {
    pub(crate) inner: Observer,
}

#[pymethods]
impl PyObserver {
    /// `kind`: "measured", "state", "history" or "estimate"; `layout`: "raw"
    /// or "trig"; `command_limit`: the amplifier range (A or V) commands are
    /// normalized by; `history_length`: readings kept by "history".
    #[new]
    #[pyo3(signature = (kind, layout, profile, command_limit, history_length = 4))]
    fn new(kind: &str, layout: &str, profile: &PyProfile, command_limit: f64, history_length: i64) -> PyResult<Self> {
        let kind = parse_kind(kind, history_length)?;
        let model = Model::from_profile(&profile.inner).map_err(to_py)?;
        let inner = Observer::new(kind, parse_layout(layout)?, &model, command_limit).map_err(to_py)?;
        Ok(PyObserver { inner })
    }

    /// Entries of the observation row.
    #[getter]
    fn width(&self) -> usize {
        self.inner.width()
    }

    /// +- bound of each entry (the row is clipped to it).
    #[getter]
    fn bounds(&self) -> Vec<f64> {
        self.inner.bounds()
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind().as_str()
    }

    /// Start of an episode: the first reading.
    fn reset(&mut self, reading: [f64; 4]) -> PyResult<()> {
        check_reading(&reading)?;
        self.inner.reset(&reading);
        Ok(())
    }

    /// One control period: the new reading and the command sent in the
    /// period that just ended (A or V; clipped to +-command_limit).
    fn update(&mut self, reading: [f64; 4], command: f64) -> PyResult<()> {
        check_reading(&reading)?;
        if !command.is_finite() {
            return Err(PyValueError::new_err(format!("command: must be a finite number (A or V), got {command}")));
        }
        self.inner.update(&reading, command);
        Ok(())
    }

    /// The observation row (new float32 array of `width` entries).
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        let mut row = vec![0f32; self.inner.width()];
        self.inner.write(&mut row);
        PyArray1::from_vec(py, row)
    }
}
