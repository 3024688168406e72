//! `_core.TaskSpec`: env-core's [`TaskSpec`] with the profile it was built
//! on, from the env's keywords (`TaskSpec::from_options`). The envs,
//! `RigEnv` and the rig session all take their contract from it.
//! Conversion only: the rules are `env_core::task`'s and `env_core::options`'.

use env_core::options::EnvOptions;
use env_core::{Model, Profile, TaskKind, TaskSpec};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::to_py;
use crate::observer_py::PyObserver;
use crate::options_py::env_options;
use crate::profile_py::PyProfile;

#[pyclass(name = "TaskSpec", module = "cartpend._core", from_py_object)]
#[derive(Clone)]
pub(crate) struct PyTaskSpec {
    pub(crate) inner: TaskSpec,
    pub(crate) profile: Profile,
    /// Width and bounds of the observer's part of a row, found once at construction.
    observer_width: usize,
    observer_bounds: Vec<f64>,
}

impl PyTaskSpec {
    /// The observer the spec's observation option gives on the profile's
    /// nominal model (or the observer profile's, where the spec has one).
    fn make_observer(&self) -> PyResult<env_core::Observer> {
        let own = Model::from_profile(&self.profile).map_err(to_py)?;
        self.inner.observation.observer(&own).map_err(to_py)
    }
}

#[pymethods]
impl PyTaskSpec {
    /// The contract of one env of `task` ("balance", "track", "swingup")
    /// with the env's keywords, as `gymnasium.make` takes them (see an env's
    /// card; `option_names(task)` lists them): each checked by env-core, the
    /// keyword named in every error.
    #[new]
    #[pyo3(signature = (task, **options))]
    fn new(task: &str, options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let kind = TaskKind::parse(task).map_err(to_py)?;
        let (profile, inner) = TaskSpec::from_options(kind, &env_options(options)?).map_err(to_py)?;
        let mut spec = PyTaskSpec { inner, profile, observer_width: 0, observer_bounds: Vec::new() };
        let observer = spec.make_observer()?; // the observation option must build on this profile
        (spec.observer_width, spec.observer_bounds) = (observer.width(), observer.bounds());
        Ok(spec)
    }

    /// "balance", "track" or "swingup".
    #[getter]
    fn task(&self) -> &'static str {
        self.inner.kind.as_str()
    }

    /// The profile the env simulates (with the keywords' changes; a copy).
    #[getter]
    fn profile(&self) -> PyProfile {
        PyProfile { inner: self.profile.clone() }
    }

    /// The profile the observer's model comes from (None: `profile`).
    #[getter]
    fn observer_profile(&self) -> Option<PyProfile> {
        self.inner.observation.observer_profile.clone().map(|inner| PyProfile { inner })
    }

    /// "current" or "voltage".
    #[getter]
    fn actuation(&self) -> &'static str {
        self.profile.actuation.as_str()
    }

    /// The command's unit: "A" or "V".
    #[getter]
    fn unit(&self) -> &'static str {
        self.profile.actuation.unit()
    }

    #[getter]
    fn action_bounds(&self) -> (f64, f64) {
        (self.inner.action.low, self.inner.action.high)
    }

    #[getter]
    fn action_low(&self) -> f64 {
        self.inner.action.low
    }

    #[getter]
    fn action_high(&self) -> f64 {
        self.inner.action.high
    }

    /// Command per action unit (the command range for normalized actions, 1 for physical ones).
    #[getter]
    fn action_scale(&self) -> f64 {
        self.inner.action.scale
    }

    /// "normalized" or "physical".
    #[getter]
    fn action_units(&self) -> &'static str {
        self.inner.action.units.as_str()
    }

    /// The command a full action gives, A or V.
    #[getter]
    fn command_range(&self) -> f64 {
        self.inner.action.command_limit()
    }

    /// The amplifier range, A or V: the reward's effort term and a history's commands are normalized by it.
    #[getter]
    fn command_limit(&self) -> f64 {
        self.inner.reward_command_limit
    }

    /// Whether actions are clipped to the box (the profile's saturation is on).
    #[getter]
    fn clip_actions(&self) -> bool {
        self.inner.action.clip
    }

    /// "measured", "state", "history" or "estimate".
    #[getter]
    fn observation(&self) -> &'static str {
        self.inner.observation.kind.as_str()
    }

    /// Readings and commands a history keeps (None for the other options).
    #[getter]
    fn history_length(&self) -> Option<usize> {
        match self.inner.observation.kind {
            env_core::ObsKind::History { k } => Some(k),
            _ => None,
        }
    }

    /// "raw" or "trig": how a reading is laid out in a row.
    #[getter]
    fn layout(&self) -> &'static str {
        self.inner.observation.layout.as_str()
    }

    #[getter]
    fn max_steps(&self) -> u64 {
        self.inner.termination.max_steps
    }

    /// The termination angle, rad (inf: none).
    #[getter]
    fn max_angle_rad(&self) -> f64 {
        self.inner.termination.max_angle_rad
    }

    /// The soft limit |x| at which an episode terminates, m.
    #[getter]
    fn x_limit_m(&self) -> f64 {
        self.inner.termination.x_limit_m
    }

    #[getter]
    fn period_s(&self) -> f64 {
        self.inner.period_s
    }

    /// The initial-state box `(low, high)`, each `[x, x_dot, theta, theta_dot]`.
    #[getter]
    fn initial_state(&self) -> ([f64; 4], [f64; 4]) {
        (self.inner.scenario.initial.low, self.inner.scenario.initial.high)
    }

    /// The kicks `[(time_s, delta_theta_dot_rad_s)]`.
    #[getter]
    fn kicks(&self) -> Vec<(f64, f64)> {
        self.inner.scenario.kicks.iter().map(|k| (k.time_s, k.delta_theta_dot_rad_s)).collect()
    }

    /// Entries of one observation row (the observer's, then the task's).
    #[getter]
    fn obs_width(&self) -> usize {
        self.observer_width + self.inner.extra_width()
    }

    /// Entries the observer writes (the task's own follow them).
    #[getter]
    fn observer_width(&self) -> usize {
        self.observer_width
    }

    /// +- bound of each entry of a row.
    #[getter]
    fn obs_bounds(&self) -> Vec<f64> {
        let mut b = self.observer_bounds.clone();
        b.extend(self.inner.extra_bounds());
        b
    }

    /// A fresh observer of the spec's option, for callers with their own readings (the rig).
    fn observer(&self) -> PyResult<PyObserver> {
        Ok(PyObserver { inner: self.make_observer()? })
    }

    /// The command (A or V) for an action: checked finite, clipped while saturating, scaled.
    fn command(&self, action: f64) -> PyResult<f64> {
        self.inner.action.command(0, action).map_err(|_| {
            pyo3::exceptions::PyValueError::new_err(format!(
                "action: must be finite, got {action}; {}",
                self.inner.action.describe(self.profile.actuation.unit())
            ))
        })
    }

    /// The reward of one step (see the env card).
    fn reward(&self, x_m: f64, theta_rad: f64, theta_dot_rad_s: f64, applied: f64, t_s: f64) -> f64 {
        self.inner.reward(x_m, theta_rad, theta_dot_rad_s, applied, t_s)
    }

    /// "angle" or "soft_limit" if `(x, theta)` terminates the episode, else None.
    fn terminated_by(&self, x_m: f64, theta_rad: f64) -> Option<&'static str> {
        self.inner.termination.terminated_by(x_m, theta_rad).map(|c| c.as_str())
    }

    /// `(terminated, truncated, cause)` after `steps` periods.
    fn outcome(&self, x_m: f64, theta_rad: f64, steps: u64) -> (bool, bool, Option<&'static str>) {
        let (a, b, c) = self.inner.termination.outcome(x_m, theta_rad, steps);
        (a, b, c.map(|c| c.as_str()))
    }

    /// The cart's target at `t_s`: Track's reference, else 0.
    fn x_ref(&self, t_s: f64) -> f64 {
        self.inner.x_ref(t_s)
    }

    /// Track's reference `(amplitude_m, period_s)`; None for the other tasks.
    #[getter]
    fn reference(&self) -> Option<(f64, f64)> {
        self.inner.reference.map(|r| (r.amplitude_m, r.period_s))
    }

    /// The task's own row entries at `t_s` (float32 values).
    fn extra(&self, t_s: f64) -> Vec<f32> {
        let mut out = vec![0f32; self.inner.extra_width()];
        self.inner.write_extra(t_s, &mut out);
        out
    }
}

/// The keywords an env of `task` takes, in card order (`env_core::options::OPTIONS`).
#[pyfunction]
pub(crate) fn option_names(task: &str) -> PyResult<Vec<&'static str>> {
    Ok(EnvOptions::names(TaskKind::parse(task).map_err(to_py)?))
}
