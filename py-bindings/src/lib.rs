//! `cartpend._core`: the Python face of `env-core`.
//!
//! This crate only converts: Python objects and numpy arrays in, numpy arrays
//! out, and every `env-core` error into a Python `ValueError` or `TypeError`
//! that names the field and what is allowed. The physics is `env-core`'s
//! [`Batch`]; a single environment is a batch of one. Nothing here panics on
//! user input: every check returns a `PyErr`.

use std::path::PathBuf;

use env_core::params::RIG_PARAMS;
use env_core::profile::BUILTIN_PROFILES;
use env_core::{Actuation, Batch, ConfigError, EffectId, InitialState, Kick, Profile, Scenario, StepError, CATALOG};
use numpy::{
    PyArray1, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadwriteArray1, PyReadwriteArray2,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// Environments above which a step releases the GIL (the batch goes parallel there too).
const DETACH_ABOVE: usize = 64;

mod baselines_py;
mod observer_py;
mod rig_py;

/// Entries a row may carry after the observer's (the task's own, e.g. Track's reference).
const MAX_EXTRA_ENTRIES: usize = 4;

pub(crate) fn config_err(e: ConfigError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn step_err(e: StepError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn effect_id(name: &str) -> PyResult<EffectId> {
    EffectId::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "effects: unknown effect {name:?}; allowed: {}",
            env_core::effect_names().join(", ")
        ))
    })
}

// ---------------------------------------------------------------- profiles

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

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

#[pymethods]
impl PyProfile {
    /// A shipped profile by name (see `Profile.builtin_names()`).
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        Profile::builtin(name).map(|inner| PyProfile { inner }).map_err(config_err)
    }

    /// Names of the shipped profiles.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        BUILTIN_PROFILES.to_vec()
    }

    /// Reads a profile from a TOML file.
    #[staticmethod]
    fn from_path(path: PathBuf) -> PyResult<Self> {
        Profile::from_path(&path).map(|inner| PyProfile { inner }).map_err(config_err)
    }

    /// Parses a profile from TOML text.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        Profile::from_toml_str(text).map(|inner| PyProfile { inner }).map_err(config_err)
    }

    /// Builds a profile from a dict shaped like a profile file
    /// (`{"actuation": "current", "rig": {...}, "effects": {"coulomb": {"on": True}}}`).
    #[staticmethod]
    fn from_dict(d: &Bound<'_, PyDict>) -> PyResult<Self> {
        let toml::Value::Table(t) = to_toml("", d.as_any())? else { unreachable!("a dict converts to a table") };
        Profile::from_table(&t).map(|inner| PyProfile { inner }).map_err(config_err)
    }

    /// Every effect off: the ideal rigid body.
    #[staticmethod]
    #[pyo3(signature = (actuation = "current"))]
    fn ideal(actuation: &str) -> PyResult<Self> {
        let a = Actuation::parse("actuation", actuation).map_err(config_err)?;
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
        self.inner.actuation = Actuation::parse("actuation", value).map_err(config_err)?;
        Ok(())
    }

    /// The value at a dotted path (`rig.cart_mass_kg`, `effects.coulomb.coulomb_n`).
    fn get(&self, path: &str) -> PyResult<f64> {
        self.inner.get(path).map_err(config_err)
    }

    /// Sets the value at a dotted path, range-checked. Checks across fields
    /// (breakaway >= Coulomb) wait for `validate()` or the profile's use, so
    /// that several changes can be made in any order.
    fn set(&mut self, path: &str, value: f64) -> PyResult<()> {
        self.inner.set(path, value).map_err(config_err)
    }

    /// The checks across fields, on the whole profile.
    fn validate(&self) -> PyResult<()> {
        self.inner.validate().map_err(config_err)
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
        self.inner.set_randomize(path, low, high).map_err(config_err)
    }

    /// The randomization ranges as `{path: (low, high)}`.
    fn randomize(&self) -> Vec<(String, f64, f64)> {
        self.inner.randomize.iter().map(|(k, r)| (k.clone(), r.low, r.high)).collect()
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

/// The effect catalog: one dict per effect (name, stage, summary, params).
#[pyfunction]
fn catalog(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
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
fn rig_params(py: Python<'_>) -> PyResult<Vec<Bound<'_, PyDict>>> {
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
fn effect_names() -> Vec<&'static str> {
    env_core::effect_names()
}

// ---------------------------------------------------------------- batch

/// N rigs of one profile, stepped together (parallel above 64), with the
/// action scaling and observation layout of a gymnasium environment.
#[pyclass(name = "Batch", module = "cartpend._core")]
struct PyBatch {
    inner: Batch,
    /// Commands in A / V / N, one per environment (scratch).
    cmd: Vec<f64>,
    /// Which environments the next masked step advances (scratch).
    active: Vec<bool>,
    /// While reading a masked step's actions: the actions of environments
    /// it does not advance are ignored (gymnasium's next-step autoreset
    /// ignores the action sent to an env that is being reset).
    reading_masked: bool,
    action_low: f64,
    action_high: f64,
    action_scale: f64,
    /// Whether actions are clipped to the box: only while the profile's
    /// amplifier saturates. With `saturation` off the box is the nominal
    /// range and a command beyond it is applied as sent, as the Rust
    /// `Batch` does, so that removing saturation is an ablation.
    clip_actions: bool,
    /// Entries each environment's observer writes.
    obs_width: usize,
    action_desc: String,
}

impl PyBatch {
    /// Environment `i`'s observation row into `row[..obs_width]`; the rest is zeroed.
    fn obs_row(&self, i: usize, row: &mut [f32]) {
        row.fill(0.0);
        if let Some(o) = self.inner.observer(i) {
            o.write(row);
        }
    }

    fn width(&self) -> usize {
        self.obs_width
    }

    /// A row width the caller asked for: at least the observer's, plus at most
    /// [`MAX_EXTRA_ENTRIES`] of the task's own.
    fn row_width(&self, asked: usize) -> usize {
        asked.clamp(self.width(), self.width() + MAX_EXTRA_ENTRIES)
    }

    /// Reads one action per environment into `self.cmd`, checked, clipped to
    /// the action space and scaled to the command unit.
    fn read_actions(&mut self, action: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.inner.len();
        if let Ok(a) = action.cast::<PyArrayDyn<f64>>() {
            let ro = a.readonly();
            self.check_shape(ro.shape())?;
            for (i, v) in ro.as_array().iter().enumerate() {
                self.cmd[i] = self.convert(i, *v)?;
            }
            return Ok(());
        }
        if let Ok(a) = action.cast::<PyArrayDyn<f32>>() {
            let ro = a.readonly();
            self.check_shape(ro.shape())?;
            for (i, v) in ro.as_array().iter().enumerate() {
                self.cmd[i] = self.convert(i, *v as f64)?;
            }
            return Ok(());
        }
        if let Ok(a) = action.cast::<PyUntypedArray>() {
            let kind = a.dtype().kind();
            if kind == b'i' || kind == b'u' || kind == b'f' {
                let as_f64 = a.call_method1("astype", ("float64",))?;
                return self.read_actions(&as_f64);
            }
            return Err(PyTypeError::new_err(format!(
                "action: dtype {} is not allowed; dtype must be float32, float64 or an integer type, {}",
                a.dtype(),
                self.action_desc
            )));
        }
        if action.is_instance_of::<PyBool>() {
            return Err(PyTypeError::new_err(format!("action: a bool is not allowed; {}", self.action_desc)));
        }
        if action.is_instance_of::<PyFloat>() || action.is_instance_of::<PyInt>() {
            if n != 1 {
                return Err(PyValueError::new_err(format!(
                    "action: a single number for {n} environments; expected shape ({n}, 1) or ({n},)"
                )));
            }
            let v: f64 = action.extract()?;
            self.cmd[0] = self.convert(0, v)?;
            return Ok(());
        }
        let numpy_scalar = action.hasattr("dtype").unwrap_or(false);
        if numpy_scalar || action.is_instance_of::<PyList>() || action.is_instance_of::<PyTuple>() {
            let arr = action.py().import("numpy")?.call_method1("asarray", (action,))?;
            if arr.cast::<PyUntypedArray>().map(|a| a.dtype().kind() == b'O').unwrap_or(true) {
                return Err(PyTypeError::new_err(format!(
                    "action: {} does not convert to a numeric array; {}",
                    type_name(action),
                    self.action_desc
                )));
            }
            return self.read_actions(&arr);
        }
        Err(PyTypeError::new_err(format!("action: {} is not allowed; {}", type_name(action), self.action_desc)))
    }

    fn check_shape(&self, shape: &[usize]) -> PyResult<()> {
        let n = self.inner.len();
        let ok = match shape {
            [a] => *a == n,
            [a, 1] => *a == n,
            [] => n == 1,
            _ => false,
        };
        if ok {
            Ok(())
        } else {
            let want = if n == 1 { "(1,)".to_string() } else { format!("({n}, 1) or ({n},)") };
            Err(PyValueError::new_err(format!("action: shape {shape:?} is not allowed; expected {want}")))
        }
    }

    #[inline]
    fn convert(&self, i: usize, v: f64) -> PyResult<f64> {
        if self.reading_masked && !self.active[i] {
            return Ok(0.0);
        }
        if !v.is_finite() {
            let idx = if self.inner.len() == 1 { String::new() } else { format!("[{i}]") };
            return Err(PyValueError::new_err(format!(
                "action{idx}: must be a finite number, got {v}; {}",
                self.action_desc
            )));
        }
        let v = if self.clip_actions { v.clamp(self.action_low, self.action_high) } else { v };
        Ok(v * self.action_scale)
    }

    /// A diverged integration is reported, never passed on as a NaN observation.
    fn check_finite(&self, i: usize) -> PyResult<()> {
        let s = self.inner.state(i).to_array();
        if s.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        Err(PyValueError::new_err(format!(
            "env {i}: the simulation diverged (state {s:?} after {} steps): the profile's values make the \
             integration unstable; use more rig.substeps or a shorter rig.control_period_s, and reset the environment",
            self.inner.slot(i).steps
        )))
    }

    fn check_index(&self, i: usize) -> PyResult<()> {
        if i >= self.inner.len() {
            return Err(PyIndexError::new_err(format!("env index {i}: must be in [0, {})", self.inner.len())));
        }
        Ok(())
    }

    fn run_step(&mut self, py: Python<'_>, masked: bool) -> PyResult<()> {
        let (inner, cmd, active) = (&mut self.inner, &self.cmd, &self.active);
        let mut go = move || if masked { inner.step_where(cmd, active) } else { inner.step(cmd) };
        let r = if cmd.len() > DETACH_ABOVE { py.detach(go) } else { go() };
        r.map_err(step_err)
    }
}

#[pymethods]
impl PyBatch {
    /// `num_envs` rigs, environment i seeded with `seed + i` and already reset.
    ///
    /// `initial_low`/`initial_high` bound the uniform initial state
    /// `[x, x_dot, theta, theta_dot]`; `kicks` are `(time_s, delta_theta_dot_rad_s)`.
    /// Actions are clipped to `[action_low, action_high]` (with the profile's
    /// `saturation` on; off, they are applied as sent) and multiplied by
    /// `action_scale` to give the command (A, V or N). `observation` is
    /// "measured", "state", "history" (of `history_length` readings and
    /// commands) or "estimate"; `layout` "raw" or "trig"; each reading's
    /// entries are clipped to +-`obs_bound` (one bound per entry of the
    /// layout; default the observer's). Commands are normalized by
    /// `command_limit` in a history (default: the action range times
    /// `action_scale`, i.e. the amplifier range).
    #[new]
    #[pyo3(signature = (profile, num_envs, seed, initial_low, initial_high, kicks, action_low, action_high,
                        action_scale, observation = "measured", layout = "raw", obs_bound = None,
                        history_length = 4, command_limit = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        profile: &PyProfile,
        num_envs: usize,
        seed: u64,
        initial_low: [f64; 4],
        initial_high: [f64; 4],
        kicks: Vec<(f64, f64)>,
        action_low: f64,
        action_high: f64,
        action_scale: f64,
        observation: &str,
        layout: &str,
        obs_bound: Option<Vec<f64>>,
        history_length: i64,
        command_limit: Option<f64>,
    ) -> PyResult<Self> {
        let kind = observer_py::parse_kind(observation, history_length)?;
        let layout = observer_py::parse_layout(layout)?;
        if !(action_low.is_finite() && action_high.is_finite() && action_low < action_high) {
            return Err(PyValueError::new_err(format!(
                "action bounds: must be finite with low < high, got [{action_low}, {action_high}]"
            )));
        }
        if !(action_scale.is_finite() && action_scale > 0.0) {
            return Err(PyValueError::new_err(format!("action_scale: must be finite and > 0, got {action_scale}")));
        }
        let scenario = Scenario {
            initial: InitialState { low: initial_low, high: initial_high },
            kicks: kicks.into_iter().map(|(time_s, d)| Kick { time_s, delta_theta_dot_rad_s: d }).collect(),
        };
        let unit = profile.inner.actuation.unit();
        let action_desc = format!(
            "allowed: finite numbers in [{action_low}, {action_high}] (x {action_scale} {unit})"
        );
        let mut inner = Batch::new(profile.inner.clone(), scenario, num_envs, seed).map_err(config_err)?;
        let limit = command_limit.unwrap_or(action_scale * action_low.abs().max(action_high.abs()));
        inner.set_observer(kind, layout, limit, obs_bound.as_deref()).map_err(config_err)?;
        let obs_width = inner.observer(0).map_or(0, |o| o.width());
        Ok(PyBatch {
            inner,
            cmd: vec![0.0; num_envs],
            active: vec![true; num_envs],
            reading_masked: false,
            action_low,
            action_high,
            action_scale,
            clip_actions: profile.inner.is_on(EffectId::Saturation),
            obs_width,
            action_desc,
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// Width of one observation row (the observer's: 4 raw, 5 trig, k (4 or 5) + k for a history).
    #[getter]
    fn obs_width(&self) -> usize {
        self.width()
    }

    /// Control period, s.
    #[getter]
    fn period_s(&self) -> f64 {
        self.inner.slot(0).model.period_s
    }

    /// Command unit: "A", "V" or "N".
    #[getter]
    fn unit(&self) -> &'static str {
        self.inner.profile().actuation.unit()
    }

    /// The batch's profile (a copy).
    #[getter]
    fn profile(&self) -> PyProfile {
        PyProfile { inner: self.inner.profile().clone() }
    }

    /// Steps a batch of one: returns `(obs, x, x_dot, theta, theta_dot, steps, applied)`,
    /// `obs` a new float32 array of `width` (the observer's, plus up to 4) entries, the rest 0.
    fn step_one<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        width: usize,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, f64, f64, f64, u64, f64)> {
        if self.inner.len() != 1 {
            return Err(PyValueError::new_err("step_one: only for a batch of one environment"));
        }
        self.read_actions(action)?;
        self.inner.step(&self.cmd).map_err(step_err)?;
        self.check_finite(0)?;
        let mut row = vec![0f32; self.row_width(width)];
        self.obs_row(0, &mut row);
        let s = self.inner.state(0);
        let slot = self.inner.slot(0);
        Ok((PyArray1::from_vec(py, row), s.x_m, s.x_dot_m_s, s.theta_rad, s.theta_dot_rad_s, slot.steps, slot.applied))
    }

    /// Steps every environment (or, with `active`, only those flagged) and
    /// writes observations, true states `[x, x_dot, theta, theta_dot]`, step
    /// counts and applied commands (A / V / N) into the given arrays.
    #[pyo3(signature = (action, obs, state, steps, applied, active = None))]
    fn step(
        &mut self,
        py: Python<'_>,
        action: &Bound<'_, PyAny>,
        obs: PyReadwriteArray2<'_, f32>,
        state: PyReadwriteArray2<'_, f64>,
        steps: PyReadwriteArray1<'_, i64>,
        applied: PyReadwriteArray1<'_, f64>,
        active: Option<numpy::PyReadonlyArray1<'_, bool>>,
    ) -> PyResult<()> {
        let masked = match &active {
            Some(a) => {
                let a = a.as_slice().map_err(|e| PyValueError::new_err(format!("active: {e}")))?;
                if a.len() != self.inner.len() {
                    return Err(PyValueError::new_err(format!(
                        "active: expected {} flags, got {}",
                        self.inner.len(),
                        a.len()
                    )));
                }
                self.active.copy_from_slice(a);
                true
            }
            None => false,
        };
        self.reading_masked = masked;
        let read = self.read_actions(action);
        self.reading_masked = false;
        read?;
        self.run_step(py, masked)?;
        // Checked before the buffers are written: a diverged step leaves the
        // caller's arrays as they were (the last finite step), never NaN.
        let b = &self.inner;
        if let Some(i) = (0..b.len()).find(|&i| {
            !(b.x_m[i].is_finite() && b.x_dot_m_s[i].is_finite() && b.theta_rad[i].is_finite() && b.theta_dot_rad_s[i].is_finite())
        }) {
            return self.check_finite(i);
        }
        self.fill(obs, state, steps, applied)
    }

    /// Writes the current observations, states, step counts and applied commands.
    fn fill(
        &self,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut state: PyReadwriteArray2<'_, f64>,
        mut steps: PyReadwriteArray1<'_, i64>,
        mut applied: PyReadwriteArray1<'_, f64>,
    ) -> PyResult<()> {
        let n = self.inner.len();
        let w = obs.shape()[1];
        if obs.shape()[0] != n || w != self.row_width(w) {
            return Err(PyValueError::new_err(format!(
                "obs: shape must be ({n}, {}..{})",
                self.width(),
                self.width() + MAX_EXTRA_ENTRIES
            )));
        }
        if state.shape() != [n, 4] || steps.len() != n || applied.len() != n {
            return Err(PyValueError::new_err(format!("state, steps, applied: shapes must be ({n}, 4), ({n},), ({n},)")));
        }
        if !(obs.is_c_contiguous() && state.is_c_contiguous()) {
            return Err(PyValueError::new_err("obs, state: output arrays must be C-contiguous"));
        }
        let bad = |e| PyValueError::new_err(format!("output arrays must be C-contiguous: {e}"));
        let obs = obs.as_slice_mut().map_err(bad)?;
        let state = state.as_slice_mut().map_err(bad)?;
        let steps = steps.as_slice_mut().map_err(bad)?;
        let applied = applied.as_slice_mut().map_err(bad)?;
        let b = &self.inner;
        for i in 0..n {
            self.obs_row(i, &mut obs[i * w..(i + 1) * w]);
            state[i * 4] = b.x_m[i];
            state[i * 4 + 1] = b.x_dot_m_s[i];
            state[i * 4 + 2] = b.theta_rad[i];
            state[i * 4 + 3] = b.theta_dot_rad_s[i];
            let slot = b.slot(i);
            steps[i] = slot.steps as i64;
            applied[i] = slot.applied;
        }
        Ok(())
    }

    /// Resets every environment; with `seed`, environment i restarts its stream from `seed + i`.
    #[pyo3(signature = (seed = None))]
    fn reset_all(&mut self, seed: Option<u64>) -> PyResult<()> {
        self.inner.reset_all(seed).map_err(config_err)
    }

    /// Resets environment `i`; with `seed`, its stream restarts from it.
    #[pyo3(signature = (i, seed = None))]
    fn reset_env(&mut self, i: usize, seed: Option<u64>) -> PyResult<()> {
        self.check_index(i)?;
        self.inner.reset_env(i, seed).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Resets the environments whose flag is set, continuing their streams.
    fn reset_where(&mut self, mask: numpy::PyReadonlyArray1<'_, bool>) -> PyResult<()> {
        let m = mask.as_slice().map_err(|e| PyValueError::new_err(format!("mask: {e}")))?;
        if m.len() != self.inner.len() {
            return Err(PyValueError::new_err(format!("mask: expected {} flags, got {}", self.inner.len(), m.len())));
        }
        for (i, &on) in m.iter().enumerate() {
            if on {
                self.inner.reset_env(i, None).map_err(|e| PyValueError::new_err(e.to_string()))?;
            }
        }
        Ok(())
    }

    /// The observation row of environment `i` (new float32 array of `width`).
    #[pyo3(signature = (i, width = 0))]
    fn observation<'py>(&self, py: Python<'py>, i: usize, width: usize) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.check_index(i)?;
        let mut row = vec![0f32; self.row_width(width)];
        self.obs_row(i, &mut row);
        Ok(PyArray1::from_vec(py, row))
    }

    /// +- bound of each entry of the observer's row.
    #[getter]
    fn obs_bounds(&self) -> Vec<f64> {
        self.inner.observer(0).map_or_else(Vec::new, |o| o.bounds())
    }

    /// The measured reading `(x, x_dot, theta, theta_dot)` of environment `i`
    /// (float64, before any observer), as the rig would report it.
    fn reading(&self, i: usize) -> PyResult<(f64, f64, f64, f64)> {
        self.check_index(i)?;
        let r = self.inner.observation(i);
        Ok((r[0], r[1], r[2], r[3]))
    }

    /// True state `(x, x_dot, theta, theta_dot)` of environment `i`.
    fn state(&self, i: usize) -> PyResult<(f64, f64, f64, f64)> {
        self.check_index(i)?;
        let s = self.inner.state(i);
        Ok((s.x_m, s.x_dot_m_s, s.theta_rad, s.theta_dot_rad_s))
    }

    /// Overwrites the true state of environment `i`.
    fn set_state(&mut self, i: usize, s: [f64; 4]) -> PyResult<()> {
        self.check_index(i)?;
        self.inner.set_state(i, env_core::State::from_array(s)).map_err(step_err)
    }

    /// The command that reached the motor in the last period (A / V / N).
    fn applied(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.slot(i).applied)
    }

    /// Control periods since environment `i`'s reset.
    fn steps(&self, i: usize) -> PyResult<u64> {
        self.check_index(i)?;
        Ok(self.inner.slot(i).steps)
    }

    /// Amplifier limit of environment `i` in command units (inf when saturation is off).
    fn amp_limit(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.slot(i).model.amp.limit)
    }

    /// Soft-limit position of environment `i`, m (inf when the effect is off).
    fn soft_limit_m(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.slot(i).model.soft_limit_m)
    }

    /// Hard-stop position (rail end) of environment `i`, m.
    fn rail_half_length_m(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.slot(i).model.rail_half_length_m)
    }

    /// Adds `delta_theta_dot_rad_s` to environment `i`'s angular velocity now.
    fn kick(&mut self, i: usize, delta_theta_dot_rad_s: f64) -> PyResult<()> {
        self.check_index(i)?;
        self.inner.kick(i, delta_theta_dot_rad_s).map_err(step_err)
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyProfile>()?;
    m.add_class::<PyBatch>()?;
    m.add_class::<observer_py::PyObserver>()?;
    m.add_function(wrap_pyfunction!(catalog, m)?)?;
    m.add_function(wrap_pyfunction!(rig_params, m)?)?;
    m.add_function(wrap_pyfunction!(effect_names, m)?)?;
    baselines_py::register(m)?;
    rig_py::register(m)?;
    Ok(())
}
