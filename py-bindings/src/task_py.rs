//! `_core.TaskSpec`: env-core's [`TaskSpec`] with the profile it was built
//! on. The envs, `RigEnv` and the rig session all take their contract from
//! it. Conversion only: the rules are `env_core::task`'s.

use env_core::{
    ActionSpec, EffectId, InitialState, Kick, Model, ObservationSpec, Observer, Profile, Reference, Scenario, TaskKind,
    TaskSpec, Termination,
};
use pyo3::prelude::*;

use crate::errors::to_py;
use crate::observer_py::{parse_kind, PyObserver};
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
    fn make_observer(&self) -> PyResult<Observer> {
        let own = Model::from_profile(&self.profile).map_err(to_py)?;
        let model = self.inner.observation.observer_model(&own).map_err(to_py)?;
        let o = &self.inner.observation;
        let mut obs = Observer::new(o.kind, o.layout, &model, o.command_limit).map_err(to_py)?;
        if let Some(b) = &o.reading_bounds {
            obs = obs.with_reading_bounds(b).map_err(to_py)?;
        }
        Ok(obs)
    }
}

#[pymethods]
impl PyTaskSpec {
    /// The contract of one env of `task` ("balance", "track", "swingup") on
    /// `profile`. Actions in [`action_low`, `action_high`] are multiplied by
    /// `action_scale` to give the command (A or V), clipped to the box while
    /// the profile's `saturation` is on. `command_limit` (A or V) normalizes
    /// the reward's effort term and a history's commands. The soft limit and
    /// the control period are the profile's. `observer_profile`: the profile
    /// the observer's model comes from (the one the deployed policy's observer
    /// is built on), default `profile`.
    #[new]
    #[pyo3(signature = (task, profile, *, action_low, action_high, action_scale, command_limit,
                        observation = "measured", history_length = 4, obs_bound = None,
                        max_angle_rad = None, max_steps, initial_low, initial_high, kicks,
                        reference_amplitude_m = None, reference_period_s = None, observer_profile = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        task: &str,
        profile: &PyProfile,
        action_low: f64,
        action_high: f64,
        action_scale: f64,
        command_limit: f64,
        observation: &str,
        history_length: i64,
        obs_bound: Option<Vec<f64>>,
        max_angle_rad: Option<f64>,
        max_steps: u64,
        initial_low: [f64; 4],
        initial_high: [f64; 4],
        kicks: Vec<(f64, f64)>,
        reference_amplitude_m: Option<f64>,
        reference_period_s: Option<f64>,
        observer_profile: Option<PyProfile>,
    ) -> PyResult<Self> {
        let kind = TaskKind::parse(task).map_err(to_py)?;
        let defaults = kind.defaults();
        let p = &profile.inner;
        let clip = p.is_on(EffectId::Saturation);
        let reference = defaults.reference.map(|r| Reference {
            amplitude_m: reference_amplitude_m.unwrap_or(r.amplitude_m),
            period_s: reference_period_s.unwrap_or(r.period_s),
        });
        let inner = TaskSpec {
            kind,
            action: ActionSpec::new(action_low, action_high, action_scale, clip).map_err(to_py)?,
            observation: ObservationSpec {
                kind: parse_kind(observation, history_length)?,
                layout: defaults.layout,
                command_limit,
                reading_bounds: obs_bound,
                observer_profile: observer_profile.map(|p| p.inner),
            },
            termination: Termination {
                max_angle_rad: max_angle_rad.or(defaults.max_angle_rad).unwrap_or(f64::INFINITY),
                x_limit_m: p.get("effects.soft_limit.soft_limit_m").map_err(to_py)?,
                max_steps,
            },
            scenario: Scenario {
                initial: InitialState { low: initial_low, high: initial_high },
                kicks: kicks.into_iter().map(|(time_s, d)| Kick { time_s, delta_theta_dot_rad_s: d }).collect(),
            },
            reference,
            reward_command_limit: command_limit,
            period_s: p.get("rig.control_period_s").map_err(to_py)?,
        };
        inner.validate().map_err(to_py)?;
        let mut spec = PyTaskSpec { inner, profile: p.clone(), observer_width: 0, observer_bounds: Vec::new() };
        let observer = spec.make_observer()?; // the observation option must build on this profile
        (spec.observer_width, spec.observer_bounds) = (observer.width(), observer.bounds());
        Ok(spec)
    }

    /// "balance", "track" or "swingup".
    #[getter]
    fn task(&self) -> &'static str {
        self.inner.kind.as_str()
    }

    #[getter]
    fn profile(&self) -> PyProfile {
        PyProfile { inner: self.profile.clone() }
    }

    #[getter]
    fn action_bounds(&self) -> (f64, f64) {
        (self.inner.action.low, self.inner.action.high)
    }

    /// Whether actions are clipped to the box (the profile's saturation is on).
    #[getter]
    fn clip_actions(&self) -> bool {
        self.inner.action.clip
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

/// A task's defaults, as on its card: `{episode_length_s, initial_low,
/// initial_high, kicks, max_angle_rad (None: no limit), layout,
/// reference_amplitude_m, reference_period_s}`.
#[pyfunction]
pub(crate) fn task_defaults<'py>(py: Python<'py>, task: &str) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let d = TaskKind::parse(task).map_err(to_py)?.defaults();
    let out = pyo3::types::PyDict::new(py);
    out.set_item("episode_length_s", d.episode_length_s)?;
    out.set_item("initial_low", d.initial.low.to_vec())?;
    out.set_item("initial_high", d.initial.high.to_vec())?;
    out.set_item("kicks", d.kicks.iter().map(|k| (k.time_s, k.delta_theta_dot_rad_s)).collect::<Vec<_>>())?;
    out.set_item("max_angle_rad", d.max_angle_rad)?;
    out.set_item("layout", d.layout.as_str())?;
    out.set_item("reference_amplitude_m", d.reference.map(|r| r.amplitude_m))?;
    out.set_item("reference_period_s", d.reference.map(|r| r.period_s))?;
    Ok(out)
}
