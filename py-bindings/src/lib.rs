//! `cartpend._core`: the Python face of `env-core` and `rig`.
//!
//! This crate only converts: Python objects and numpy arrays in, numpy
//! arrays out, and every core error into a Python exception through one
//! bridge ([`errors`]). The env's contract is `env_core::task`'s, its physics
//! `env_core::TaskBatch`'s; a single environment is a batch of one. Nothing
//! here panics on user input: every check returns a `PyErr`.
//!
//! One file per concept: [`profile_py`] (profiles), [`catalog_py`] (the
//! effect catalog), [`options_py`] (the env keywords), [`task_py`] (the task spec), [`batch_py`] (stepping),
//! [`observer_py`] (the observer for callers with their own readings),
//! [`baselines_py`] (LQR and the benchmark sweep), [`rig_py`] (the rig),
//! [`tools_py`] (the Rust command-line tools, for the wheel's console scripts).

use pyo3::prelude::*;

mod baselines_py;
mod batch_py;
mod catalog_py;
mod errors;
mod observer_py;
mod options_py;
mod profile_py;
mod rig_py;
mod task_py;
mod tools_py;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<profile_py::PyProfile>()?;
    m.add_class::<task_py::PyTaskSpec>()?;
    m.add_class::<batch_py::PyBatch>()?;
    m.add_class::<observer_py::PyObserver>()?;
    m.add_function(wrap_pyfunction!(catalog_py::catalog, m)?)?;
    m.add_function(wrap_pyfunction!(catalog_py::rig_params, m)?)?;
    m.add_function(wrap_pyfunction!(catalog_py::effect_names, m)?)?;
    m.add_function(wrap_pyfunction!(task_py::option_names, m)?)?;
    m.add_function(wrap_pyfunction!(profile_py::load_profile, m)?)?;
    m.add_function(wrap_pyfunction!(batch_py::cause_names, m)?)?;
    baselines_py::register(m)?;
    rig_py::register(m)?;
    tools_py::register(m)?;
    Ok(())
}
