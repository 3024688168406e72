//! The effect catalog and the rig constants, as lists of dicts.

use env_core::params::RIG_PARAMS;
use env_core::CATALOG;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The effect catalog: one dict per effect (name, stage, summary, params).
#[pyfunction]
pub(crate) fn catalog(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    CATALOG
        .iter()
        .map(|e| {
            let d = PyDict::new(py);
            d.set_item("name", e.name)?;
            d.set_item("stage", format!("{:?}", e.stage).to_lowercase())?;
            d.set_item("summary", e.summary)?;
            let params = e.params.iter().map(|p| param_dict(py, p)).collect::<PyResult<Vec<_>>>()?;
            d.set_item("params", params)?;
            Ok(d)
        })
        .collect()
}

/// The rig constants (not switchable): one dict per parameter.
#[pyfunction]
pub(crate) fn rig_params(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
    RIG_PARAMS.iter().map(|p| param_dict(py, p)).collect()
}

fn param_dict<'py>(py: Python<'py>, p: &env_core::params::ParamSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("key", p.key)?;
    d.set_item("unit", p.unit)?;
    d.set_item("default", p.default)?;
    d.set_item("min", p.min)?;
    d.set_item("max", p.max)?;
    d.set_item("integer", p.integer)?;
    d.set_item("doc", p.doc)?;
    Ok(d)
}

/// Names of the catalog's effects, in order.
#[pyfunction]
pub(crate) fn effect_names() -> Vec<&'static str> {
    env_core::effect_names()
}

