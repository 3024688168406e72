//! Bindings of the `baselines` crate: LQR design, the report's controllers,
//! benchmark jobs, figures of merit and critical recovery. Thin: profiles
//! cross as `Profile` objects, results as dicts (their serde form, by
//! pythonize: no JSON text), trajectories as numpy arrays.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use baselines::controllers::Controller;
use baselines::rollout::Trajectory;
use baselines::{lqr, metrics, recovery, sweep};
use env_core::{Actuation, InitialState, Kick, Profile, Scenario};

use crate::errors::to_py;
use crate::profile_py::PyProfile;

/// The given profile, or `report-rig`.
fn profile_or_default(profile: Option<&PyProfile>) -> Profile {
    profile.map_or_else(Profile::report_rig, |p| p.inner.clone())
}

/// A serde value (a design, a row, figures) as Python dicts, lists and numbers.
fn to_python<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    Ok(pythonize::pythonize(py, value)?)
}

fn actuation(s: &str) -> PyResult<Actuation> {
    Actuation::parse("actuation", s).map_err(to_py)
}

/// Discrete LQR on the report's ZOH model (eq. 26 or 28): the design as a dict.
#[pyfunction]
#[pyo3(signature = (actuation_mode, q, r, profile=None))]
fn lqr_design<'py>(py: Python<'py>, actuation_mode: &str, q: [f64; 4], r: f64, profile: Option<PyRef<'py, PyProfile>>) -> PyResult<Bound<'py, PyAny>> {
    if q.iter().any(|v| !v.is_finite() || *v < 0.0) {
        return Err(PyValueError::new_err(format!("q: must be 4 finite weights >= 0, got {q:?}")));
    }
    if !r.is_finite() || r <= 0.0 {
        return Err(PyValueError::new_err(format!("r: must be finite and > 0, got {r}")));
    }
    let p = profile_or_default(profile.as_deref());
    let d = lqr::design(&p, actuation(actuation_mode)?, q, r)
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "--q/--r: no stabilizing LQR gain for q = {q:?}, r = {r}: the Riccati solver did not converge, or its gain \
                 leaves a closed-loop eigenvalue on or outside the unit circle (weights too many decades apart for \
                 float64; keep q/r within about 1e12)"
            ))
        })?;
    to_python(py, &d)
}

/// Names of the Rust controllers for one actuation mode.
#[pyfunction]
fn controller_names(actuation_mode: &str) -> PyResult<Vec<&'static str>> {
    Ok(sweep::controller_names(actuation(actuation_mode)?))
}

/// The integral LQR that follows Track's default reference, for one actuation mode.
#[pyfunction]
fn track_controller_name(actuation_mode: &str) -> PyResult<&'static str> {
    Ok(sweep::track_controller_name(actuation(actuation_mode)?))
}

/// SwingUp's designed controller for one actuation mode (energy pump, then LQR), or
/// None where none is built (the voltage drive).
#[pyfunction]
fn swingup_controller_name(actuation_mode: &str) -> PyResult<Option<&'static str>> {
    Ok(sweep::swingup_controller_name(actuation(actuation_mode)?))
}

/// Names of the benchmark's model variants of a profile (full, no-EFFECT,
/// ideal, report-identified); with `actuation_mode`, without the ablations
/// that change nothing in that mode (`sweep::is_noop`).
#[pyfunction]
#[pyo3(signature = (profile=None, actuation_mode=None))]
fn variant_names(profile: Option<PyRef<'_, PyProfile>>, actuation_mode: Option<&str>) -> PyResult<Vec<String>> {
    let base = profile_or_default(profile.as_deref());
    let v = match actuation_mode {
        None => sweep::variants(&base),
        Some(a) => sweep::variants_for(&base, actuation(a)?),
    };
    Ok(v.map_err(to_py)?.into_iter().map(|v| v.name).collect())
}

/// The profile of one benchmark variant of a base profile.
#[pyfunction]
#[pyo3(signature = (variant, profile=None))]
fn variant_profile(variant: &str, profile: Option<PyRef<'_, PyProfile>>) -> PyResult<PyProfile> {
    sweep::variants(&profile_or_default(profile.as_deref()))
        .map_err(to_py)?
        .into_iter()
        .find(|v| v.name == variant)
        .map(|v| PyProfile { inner: v.profile })
        .ok_or_else(|| PyValueError::new_err(format!("variant: unknown {variant:?}; see variant_names()")))
}

/// A Rust controller as a Python object: observation in, amplifier command out.
#[pyclass(name = "Controller", module = "cartpend._core")]
struct PyController {
    inner: Box<dyn Controller>,
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (name, profile=None))]
    fn new(name: &str, profile: Option<PyRef<'_, PyProfile>>) -> PyResult<Self> {
        let p = profile_or_default(profile.as_deref());
        Ok(PyController { inner: sweep::make_controller(name, &p).map_err(to_py)? })
    }

    /// Amplifier command (A or V) for a measured observation [x, x_dot, theta, theta_dot].
    fn command(&mut self, obs: [f64; 4]) -> PyResult<f64> {
        if let Some(v) = obs.iter().find(|v| !v.is_finite()) {
            return Err(PyValueError::new_err(format!("obs: must be finite, got {v}")));
        }
        Ok(self.inner.command(&obs))
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name()
    }
}

fn scenario(initial: [f64; 4], kicks: Vec<(f64, f64)>) -> PyResult<Scenario> {
    let sc = Scenario {
        initial: InitialState::fixed(initial),
        kicks: kicks.into_iter().map(|(t, d)| Kick { time_s: t, delta_theta_dot_rad_s: d }).collect(),
    };
    sc.validate().map_err(to_py)?;
    Ok(sc)
}

type Run<'py> = (Bound<'py, PyAny>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);

fn rows<'py>(py: Python<'py>, v: &[[f64; 4]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = v.iter().flatten().copied().collect();
    Ok(PyArray1::from_vec(py, flat).reshape([v.len(), 4])?)
}

fn run_arrays<'py>(py: Python<'py>, row: Bound<'py, PyAny>, tr: Trajectory) -> PyResult<Run<'py>> {
    let (states, obs) = (rows(py, &tr.state)?, rows(py, &tr.obs)?);
    Ok((row, PyArray1::from_vec(py, tr.t_s), states, obs, PyArray1::from_vec(py, tr.command)))
}

/// Runs one benchmark job in Rust (GIL released): returns the row as a dict
/// and the trajectory (t, states N x 4, observations N x 4, commands).
#[pyfunction]
#[pyo3(signature = (controller, actuation_mode, variant, seed, seconds, initial, kicks, profile=None))]
#[allow(clippy::too_many_arguments)]
fn run_job<'py>(
    py: Python<'py>,
    controller: &str,
    actuation_mode: &str,
    variant: &str,
    seed: u64,
    seconds: f64,
    initial: [f64; 4],
    kicks: Vec<(f64, f64)>,
    profile: Option<PyRef<'py, PyProfile>>,
) -> PyResult<Run<'py>> {
    if !seconds.is_finite() || seconds <= 0.0 || seconds > 3600.0 {
        return Err(PyValueError::new_err(format!("seconds: must be in (0, 3600], got {seconds}")));
    }
    let base = profile_or_default(profile.as_deref());
    let v = sweep::variants(&base)
        .map_err(to_py)?
        .into_iter()
        .find(|v| v.name == variant)
        .ok_or_else(|| PyValueError::new_err(format!("variant: unknown {variant:?}; see variant_names()")))?;
    let act = actuation(actuation_mode)?;
    if !sweep::controller_names(act).contains(&controller) {
        return Err(PyValueError::new_err(format!(
            "controller: {controller:?} is not for {actuation_mode} drive; allowed: {}",
            sweep::controller_names(act).join(", ")
        )));
    }
    let job = sweep::Job { controller: controller.to_string(), actuation: act, variant: v, seed };
    let sc = scenario(initial, kicks)?;
    let (row, tr) = py.detach(|| sweep::run_job(&job, &sc, seconds)).map_err(to_py)?;
    let row = to_python(py, &row)?;
    run_arrays(py, row, tr)
}

/// Figures of merit (a dict) of a trajectory recorded elsewhere (e.g. a
/// stable-baselines3 policy on the Python env): the same code as Rust runs
/// use. `states`: N x 4 (or flat, 4 N).
#[pyfunction]
fn figures<'py>(
    py: Python<'py>,
    t_s: PyReadonlyArray1<'py, f64>,
    states: PyReadonlyArrayDyn<'py, f64>,
    commands: PyReadonlyArray1<'py, f64>,
    soft_limit_m: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let t = t_s.as_slice().map_err(|e| PyValueError::new_err(format!("t_s: {e}")))?;
    let s = states.as_slice().map_err(|e| PyValueError::new_err(format!("states: {e}")))?;
    let u = commands.as_slice().map_err(|e| PyValueError::new_err(format!("commands: {e}")))?;
    if s.len() != 4 * t.len() || u.len() != t.len() {
        return Err(PyValueError::new_err(format!(
            "shapes: t ({}), states ({} = 4 x len(t) expected), commands ({}) disagree",
            t.len(),
            s.len(),
            u.len()
        )));
    }
    if t.iter().chain(s).chain(u).any(|v| !v.is_finite()) {
        return Err(PyValueError::new_err("trajectory: contains NaN or infinity"));
    }
    let tr = Trajectory {
        t_s: t.to_vec(),
        state: s.chunks(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
        obs: vec![],
        command: u.to_vec(),
    };
    to_python(py, &metrics::figures(&tr, soft_limit_m))
}

/// Report 4.2.3: the largest initial angle a controller recovers from (bisection).
#[pyfunction]
#[pyo3(signature = (controller, actuation_mode, hi_rad=1.2, tol_rad=0.005, seed=0, profile=None))]
fn critical_angle(
    py: Python<'_>,
    controller: &str,
    actuation_mode: &str,
    hi_rad: f64,
    tol_rad: f64,
    seed: u64,
    profile: Option<PyRef<'_, PyProfile>>,
) -> PyResult<f64> {
    let mut p = profile_or_default(profile.as_deref());
    p.actuation = actuation(actuation_mode)?;
    sweep::make_controller(controller, &p).map_err(to_py)?;
    let name = controller.to_string();
    let q = p.clone();
    let make = move || sweep::make_controller(&name, &q).expect("checked above");
    Ok(py.detach(|| recovery::critical_angle(&p, &make, hi_rad, tol_rad, seed)))
}

/// Adds this module's functions and classes to `_core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    m.add_function(wrap_pyfunction!(lqr_design, m)?)?;
    m.add_function(wrap_pyfunction!(controller_names, m)?)?;
    m.add_function(wrap_pyfunction!(track_controller_name, m)?)?;
    m.add_function(wrap_pyfunction!(swingup_controller_name, m)?)?;
    m.add_function(wrap_pyfunction!(variant_names, m)?)?;
    m.add_function(wrap_pyfunction!(variant_profile, m)?)?;
    m.add_function(wrap_pyfunction!(run_job, m)?)?;
    m.add_function(wrap_pyfunction!(figures, m)?)?;
    m.add_function(wrap_pyfunction!(critical_angle, m)?)?;
    Ok(())
}
