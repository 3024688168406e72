//! `cartpend._core.Profile`: a rig profile, converted to and from Python values.

use std::path::PathBuf;

use env_core::profile::BUILTIN_PROFILES;
use env_core::{Actuation, ConfigError, EffectId, Profile};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::errors::to_py;

/// A catalog effect by name, or a `ValueError` listing the names.
pub(crate) fn effect_id(name: &str) -> PyResult<EffectId> {
    EffectId::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "effects: unknown effect {name:?}; allowed: {}",
            env_core::effect_names().join(", ")
        ))
    })
}

/// The Python type's name, for error messages.
pub(crate) fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// A rig profile: the rig's constants, which effects are on, their values and
/// domain-randomization ranges. Every value is range-checked on the way in.
#[pyclass(name = "Profile", module = "cartpend._core", from_py_object)]
#[derive(Clone)]
pub(crate) struct PyProfile {
    pub(crate) inner: Profile,
}

/// Converts a Python value (dict, list, str, bool, int, float) into TOML.
fn to_toml(field: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| PyValueError::new_err(format!("{field}: integer out of range")))?;
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(f) = v.cast::<PyFloat>() {
        return Ok(toml::Value::Float(f.value()));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_str()?.to_string()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, val) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                PyTypeError::new_err(format!("{field}: keys must be strings, got {}", type_name(&k)))
            })?;
            let sub = if field.is_empty() { key.clone() } else { format!("{field}.{key}") };
            t.insert(key, to_toml(&sub, &val)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in v.try_iter()?.enumerate() {
            out.push(to_toml(&format!("{field}[{i}]"), &item?)?);
        }
        return Ok(toml::Value::Array(out));
    }
    // numpy scalars and other numbers
    if let Ok(f) = v.extract::<f64>() {
        return Ok(toml::Value::Float(f));
    }
    Err(PyTypeError::new_err(format!(
        "{field}: must be a dict, list, str, bool, int or float, got {}",
        type_name(v)
    )))
}

/// A profile from a keyword's value (`profile=`, `observer_profile=`,
/// `cartpend.load_profile`): a `Profile` (copied), a built-in name or a path
/// (one rule, [`Profile::load`]; a `pathlib.Path` is always a path), a dict
/// shaped like a profile file, or `{"base": NAME_OR_PATH_OR_PROFILE, ...}`:
/// that profile with the dict's values on top ([`Profile::overlay`]).
/// `None` is `report-rig`. Errors name `field`.
pub(crate) fn profile_from_py(field: &str, v: &Bound<'_, PyAny>) -> PyResult<Profile> {
    let in_field = |e: ConfigError| {
        let inner = if e.field == "profile" { field.to_string() } else { format!("{field}.{}", e.field) };
        to_py(ConfigError::new(inner, e.message))
    };
    if let Ok(p) = v.cast::<PyProfile>() {
        return Ok(p.borrow().inner.clone());
    }
    if v.is_none() {
        return Ok(Profile::report_rig());
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Profile::load(s.to_str()?).map_err(in_field);
    }
    let os = v.py().import("os")?;
    if v.is_instance(&os.getattr("PathLike")?)? {
        let path: PathBuf = v.extract()?;
        return Profile::from_path(&path).map_err(in_field);
    }
    let Ok(d) = v.cast::<PyDict>() else {
        return Err(PyTypeError::new_err(format!(
            "{field}: must be a built-in name, a path, a dict or a cartpend.Profile, got {}",
            type_name(v)
        )));
    };
    let toml::Value::Table(mut t) = to_toml("", d.as_any())? else { unreachable!("a dict converts to a table") };
    let Some(base) = d.get_item("base")? else { return Profile::from_table(&t).map_err(in_field) };
    if base.is_instance_of::<PyDict>() {
        return Err(PyTypeError::new_err(format!("{field}.base: must be a built-in name, a path or a cartpend.Profile, not a dict")));
    }
    let base = profile_from_py(&format!("{field}.base"), &base)?;
    t.remove("base");
    base.overlay(&t).map_err(in_field)
}

/// `cartpend.load_profile`: a profile from a name, a path, a dict or a Profile (see `profile_from_py`).
#[pyfunction]
#[pyo3(signature = (profile = None))]
pub(crate) fn load_profile(profile: Option<&Bound<'_, PyAny>>) -> PyResult<PyProfile> {
    let inner = match profile {
        Some(p) => profile_from_py("profile", p)?,
        None => Profile::report_rig(),
    };
    Ok(PyProfile { inner })
}

#[pymethods]
impl PyProfile {
    /// A profile by name or by path, the rule of every entry point: an
    /// argument ending in `.toml` or holding a `/` is a path, any other a
    /// built-in name; a name that is also a file here is refused.
    #[staticmethod]
    fn load(arg: &str) -> PyResult<Self> {
        Profile::load(arg).map(|inner| PyProfile { inner }).map_err(to_py)
    }

    /// The rig an env seeded `seed` simulates in its first episode: every
    /// randomized range and scale group drawn (a profile without randomization).
    fn draw(&self, seed: u64) -> PyResult<Self> {
        self.inner.draw(seed).map(|inner| PyProfile { inner }).map_err(to_py)
    }

    /// A shipped profile by name (see `Profile.builtin_names()`).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        Profile::builtin(name).map(|inner| PyProfile { inner }).map_err(to_py)
    }

    /// Names of the shipped profiles.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        BUILTIN_PROFILES.to_vec()
    }

    /// Reads a profile from a TOML file.
    #[staticmethod]
    fn from_path(path: PathBuf) -> PyResult<Self> {
        Profile::from_path(&path).map(|inner| PyProfile { inner }).map_err(to_py)
    }

    /// Parses a profile from TOML text.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Profile::from_toml_str(text).map(|inner| PyProfile { inner }).map_err(to_py)
    }

    /// Builds a profile from a dict shaped like a profile file
    /// (`{"actuation": "current", "rig": {...}, "effects": {"coulomb": {"on": True}}}`).
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let toml::Value::Table(t) = to_toml("", d.as_any())? else { unreachable!("a dict converts to a table") };
        Profile::from_table(&t).map(|inner| PyProfile { inner }).map_err(to_py)
    }

    /// Every effect off: the ideal rigid body.
    #[staticmethod]
    #[pyo3(signature = (actuation = "current"))]
    fn ideal(actuation: &str) -> PyResult<Self> {
        let a = Actuation::parse("actuation", actuation).map_err(to_py)?;
        Ok(PyProfile { inner: Profile::ideal(a) })
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn description(&self) -> String {
        self.inner.description.clone()
    }

    /// "current", "voltage" or "force".
    #[getter]
    fn actuation(&self) -> &'static str {
        self.inner.actuation.as_str()
    }

    #[setter]
    fn set_actuation(&mut self, value: &str) -> PyResult<()> {
        self.inner.actuation = Actuation::parse("actuation", value).map_err(to_py)?;
        Ok(())
    }

    /// The value at a dotted path (`rig.cart_mass_kg`, `effects.coulomb.coulomb_n`).
    fn get(&self, path: &str) -> PyResult<f64> {
        self.inner.get(path).map_err(to_py)
    }

    /// Sets the value at a dotted path, range-checked. Checks across fields
    /// (breakaway >= Coulomb) wait for `validate()` or the profile's use, so
    /// that several changes can be made in any order.
    fn set(&mut self, path: &str, value: f64) -> PyResult<()> {
        self.inner.set(path, value).map_err(to_py)
    }

    /// The checks across fields, on the whole profile.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(to_py)
    }

    fn is_on(&self, effect: &str) -> PyResult<bool> {
        Ok(self.inner.is_on(effect_id(effect)?))
    }

    /// Switches an effect of the catalog on or off by name.
    fn set_on(&mut self, effect: &str, on: bool) -> PyResult<()> {
        self.inner.set_on(effect_id(effect)?, on);
        Ok(())
    }

    /// Draws the parameter at `path` uniformly from [low, high] at each reset.
    fn set_randomize(&mut self, path: &str, low: f64, high: f64) -> PyResult<()> {
        self.inner.set_randomize(path, low, high).map_err(to_py)
    }

    /// The randomization ranges as `{path: (low, high)}`.
    fn randomize(&self) -> Vec<(String, f64, f64)> {
        self.inner.randomize.iter().map(|(k, r)| (k.clone(), r.low, r.high)).collect()
    }

    /// One factor drawn uniformly from [low, high] at each reset multiplies
    /// the values of every parameter in `paths` (`[randomize.scale.NAME]`).
    fn set_randomize_scale(&mut self, name: &str, low: f64, high: f64, paths: Vec<String>) -> PyResult<()> {
        self.inner.set_randomize_scale(name, low, high, &paths).map_err(to_py)
    }

    /// The scale groups as `[(name, low, high, paths)]`.
    fn randomize_scales(&self) -> Vec<(String, f64, f64, Vec<String>)> {
        self.inner.randomize_scales.iter().map(|(k, g)| (k.clone(), g.low, g.high, g.paths.clone())).collect()
    }

    /// Names of the effects that are on, in catalog order.
    fn effects_on(&self) -> Vec<&'static str> {
        self.inner.effects_on()
    }

    /// The whole profile as TOML (reads back with `Profile.from_toml`).
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    fn copy(&self) -> Self {
        self.clone()
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        format!(
            "Profile(name={:?}, actuation={:?}, effects_on=[{}])",
            self.inner.name,
            self.inner.actuation.as_str(),
            self.inner.effects_on().join(", ")
        )
    }
}
