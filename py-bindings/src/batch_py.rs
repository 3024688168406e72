//! `_core.Batch`: env-core's [`TaskBatch`] for the single and vector envs.
//!
//! Conversion only: an action array in, numpy buffers out. Action scaling,
//! the observation row, reward, termination and autoreset are the task
//! spec's (`env_core::task`, `env_core::task_batch`).

use env_core::{Autoreset, Cause, StepOut, TaskBatch};
use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadwriteArray1,
    PyReadwriteArray2, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyTuple};

use crate::errors::to_py;
use crate::profile_py::{type_name, PyProfile};
use crate::task_py::PyTaskSpec;

/// Environments above which a step releases the GIL (the batch goes parallel there too).
const DETACH_ABOVE: usize = 64;

/// N envs of one task spec, stepped together (parallel above 64).
#[pyclass(name = "Batch", module = "cartpend._core")]
pub(crate) struct PyBatch {
    inner: TaskBatch,
    /// Actions as sent, action units, one per environment (scratch).
    actions: Vec<f64>,
    /// One observation row (scratch for `step_one`).
    row: Vec<f32>,
    action_desc: String,
}

fn parse_autoreset(mode: &str) -> PyResult<Autoreset> {
    match mode {
        "off" => Ok(Autoreset::Off),
        "next_step" => Ok(Autoreset::NextStep),
        "same_step" => Ok(Autoreset::SameStep),
        _ => Err(PyValueError::new_err(format!(
            "autoreset: must be \"off\", \"next_step\" or \"same_step\", got {mode:?}"
        ))),
    }
}

impl PyBatch {
    fn n(&self) -> usize {
        self.inner.len()
    }

    fn check_index(&self, i: usize) -> PyResult<()> {
        if i >= self.n() {
            return Err(to_py(env_core::StepError::BadIndex { index: i, len: self.n() }));
        }
        Ok(())
    }

    /// Reads one action per environment into `self.actions` (action units,
    /// checked for type and shape; the spec checks the values).
    fn read_actions(&mut self, action: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.n();
        // float32 first: it is what `action_space.sample()` and SB3 send.
        if let Ok(a) = action.cast::<PyArrayDyn<f32>>() {
            self.check_shape(a.shape())?;
            return self.copy_actions(a, |v| v as f64);
        }
        if let Ok(a) = action.cast::<PyArrayDyn<f64>>() {
            self.check_shape(a.shape())?;
            return self.copy_actions(a, |v| v);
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
            self.actions[0] = action.extract()?;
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

    /// Copies a checked action array into `self.actions`. A contiguous array
    /// is copied with `to_vec`, which takes no entry in numpy's borrow table
    /// (a readonly borrow registers and releases one on every call); a
    /// strided one is read through a readonly borrow.
    fn copy_actions<T: numpy::Element + Copy>(&mut self, a: &Bound<'_, PyArrayDyn<T>>, to_f64: fn(T) -> f64) -> PyResult<()> {
        match a.to_vec() {
            Ok(v) => self.actions.iter_mut().zip(v).for_each(|(d, x)| *d = to_f64(x)),
            Err(_) => {
                let ro = a.try_readonly().map_err(|e| PyValueError::new_err(format!("action: {e}")))?;
                self.actions.iter_mut().zip(ro.as_array().iter()).for_each(|(d, x)| *d = to_f64(*x));
            }
        }
        Ok(())
    }

    fn check_shape(&self, shape: &[usize]) -> PyResult<()> {
        let n = self.n();
        let ok = match shape {
            [a] | [a, 1] => *a == n,
            [] => n == 1,
            _ => false,
        };
        if ok {
            return Ok(());
        }
        let want = if n == 1 { "(1,)".to_string() } else { format!("({n}, 1) or ({n},)") };
        Err(PyValueError::new_err(format!("action: shape {shape:?} is not allowed; expected {want}")))
    }

    /// A NaN or infinite action names the env and the allowed range.
    fn step_err(&self, e: env_core::Error) -> PyErr {
        match e {
            env_core::Error::Step(env_core::StepError::NonFinite { index, value }) => {
                let idx = if self.n() == 1 { String::new() } else { format!("[{index}]") };
                PyValueError::new_err(format!("action{idx}: must be a finite number, got {value}; {}", self.action_desc))
            }
            e => to_py(e),
        }
    }

    fn run(&mut self, py: Python<'_>, out: StepOut<'_>) -> PyResult<()> {
        let (inner, actions) = (&mut self.inner, &self.actions);
        let r = if actions.len() > DETACH_ABOVE { py.detach(move || inner.step(actions, out)) } else { inner.step(actions, out) };
        r.map_err(|e| self.step_err(e))
    }

    fn check_rows(&self, name: &str, a: &PyReadwriteArray2<'_, f32>) -> PyResult<()> {
        let (n, w) = (self.n(), self.inner.width());
        if a.shape() != [n, w] {
            return Err(PyValueError::new_err(format!("{name}: shape must be ({n}, {w}), got {:?}", a.shape())));
        }
        if !a.is_c_contiguous() {
            return Err(PyValueError::new_err(format!("{name}: output arrays must be C-contiguous")));
        }
        Ok(())
    }
}

/// A `(n,)` output array as a mutable slice, or an error naming it.
fn slice_of<'a, T: numpy::Element>(name: &str, n: usize, a: &'a mut PyReadwriteArray1<'_, T>) -> PyResult<&'a mut [T]> {
    if a.len() != n {
        return Err(PyValueError::new_err(format!("{name}: shape must be ({n},), got ({},)", a.len())));
    }
    a.as_slice_mut().map_err(|e| PyValueError::new_err(format!("{name}: output arrays must be C-contiguous: {e}")))
}

#[pymethods]
impl PyBatch {
    /// `num_envs` envs of `spec`, env i seeded with `seed + i` and already
    /// reset. `autoreset`: "off" (the caller resets), "next_step" or
    /// "same_step" (gymnasium's modes).
    #[new]
    #[pyo3(signature = (spec, num_envs, seed, autoreset = "off"))]
    fn new(spec: &PyTaskSpec, num_envs: usize, seed: u64, autoreset: &str) -> PyResult<Self> {
        let mode = parse_autoreset(autoreset)?;
        let action_desc = spec.inner.action.describe(spec.profile.actuation.unit());
        let inner = TaskBatch::new(spec.profile.clone(), spec.inner.clone(), num_envs, seed, mode).map_err(to_py)?;
        let row = vec![0f32; inner.width()];
        Ok(PyBatch { inner, actions: vec![0.0; num_envs], row, action_desc })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.n()
    }

    /// Entries of one observation row (the observer's, then the task's).
    #[getter]
    fn obs_width(&self) -> usize {
        self.inner.width()
    }

    /// +- bound of each entry of a row.
    #[getter]
    fn obs_bounds(&self) -> Vec<f64> {
        self.inner.bounds()
    }

    /// Control period, s.
    #[getter]
    fn period_s(&self) -> f64 {
        self.inner.spec().period_s
    }

    /// Command unit: "A", "V" or "N".
    #[getter]
    fn unit(&self) -> &'static str {
        self.inner.batch().profile().actuation.unit()
    }

    /// The batch's profile (a copy).
    #[getter]
    fn profile(&self) -> PyProfile {
        PyProfile { inner: self.inner.batch().profile().clone() }
    }

    /// Steps a batch of one: gymnasium's `(obs, reward, terminated,
    /// truncated, info)`, `obs` a new float32 row, `info` `{}` or
    /// `{"termination": "angle" | "soft_limit" | "time_limit"}` at an
    /// episode's end. The single env returns it as it is (one call a step).
    #[allow(clippy::type_complexity)]
    fn step_one<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool, Bound<'py, PyDict>)> {
        if self.n() != 1 {
            return Err(PyValueError::new_err("step_one: only for a batch of one environment"));
        }
        self.read_actions(action)?;
        let mut row = std::mem::take(&mut self.row);
        let (mut r, mut te, mut tr, mut c) = ([0.0], [false], [false], [0u8]);
        let out = StepOut { obs: &mut row, reward: &mut r, terminated: &mut te, truncated: &mut tr, cause: &mut c, final_obs: None };
        let stepped = self.run(py, out);
        // from_slice: numpy's own buffer and one copy, cheaper than handing
        // over a Vec (which needs a base object per array).
        let obs = PyArray1::from_slice(py, &row);
        self.row = row;
        stepped?;
        let info = PyDict::new(py);
        if let Some(cause) = cause_name(c[0]) {
            info.set_item("termination", cause)?;
        }
        Ok((obs, r[0], te[0], tr[0], info))
    }

    /// Steps every environment and writes observation rows, rewards,
    /// terminated / truncated flags and cause codes (0 running, 1 angle, 2
    /// soft limit, 3 time limit) into the given arrays; with same-step
    /// autoreset, the finished envs' last rows into `final_obs`. Returns how
    /// many envs finished (terminated or truncated), so the caller builds
    /// its end-of-episode infos only when there are any. On an error no
    /// array is written.
    #[pyo3(signature = (action, obs, reward, terminated, truncated, cause, final_obs = None))]
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        py: Python<'_>,
        action: &Bound<'_, PyAny>,
        mut obs: PyReadwriteArray2<'_, f32>,
        mut reward: PyReadwriteArray1<'_, f64>,
        mut terminated: PyReadwriteArray1<'_, bool>,
        mut truncated: PyReadwriteArray1<'_, bool>,
        mut cause: PyReadwriteArray1<'_, u8>,
        mut final_obs: Option<PyReadwriteArray2<'_, f32>>,
    ) -> PyResult<usize> {
        self.read_actions(action)?;
        let n = self.n();
        self.check_rows("obs", &obs)?;
        if let Some(f) = &final_obs {
            self.check_rows("final_obs", f)?;
        }
        let bad = |e| PyValueError::new_err(format!("output arrays must be C-contiguous: {e}"));
        let out = StepOut {
            obs: obs.as_slice_mut().map_err(bad)?,
            reward: slice_of("reward", n, &mut reward)?,
            terminated: slice_of("terminated", n, &mut terminated)?,
            truncated: slice_of("truncated", n, &mut truncated)?,
            cause: slice_of("cause", n, &mut cause)?,
            final_obs: match final_obs.as_mut() {
                Some(f) => Some(f.as_slice_mut().map_err(bad)?),
                None => None,
            },
        };
        self.run(py, out)?;
        let (te, tr) = (terminated.as_slice().map_err(bad)?, truncated.as_slice().map_err(bad)?);
        Ok(te.iter().zip(tr).filter(|(a, b)| **a || **b).count())
    }

    /// Writes every env's current observation row into `obs` (after a reset).
    fn observe(&self, mut obs: PyReadwriteArray2<'_, f32>) -> PyResult<()> {
        self.check_rows("obs", &obs)?;
        let rows = obs.as_slice_mut().map_err(|e| PyValueError::new_err(format!("obs: {e}")))?;
        self.inner.write_obs(rows);
        Ok(())
    }

    /// Resets every environment; with `seed`, environment i restarts its stream from `seed + i`.
    #[pyo3(signature = (seed = None))]
    fn reset_all(&mut self, seed: Option<u64>) -> PyResult<()> {
        self.inner.reset_all(seed).map_err(to_py)
    }

    /// Resets environment `i`; with `seed`, its stream restarts from it.
    #[pyo3(signature = (i, seed = None))]
    fn reset_env(&mut self, i: usize, seed: Option<u64>) -> PyResult<()> {
        self.inner.reset_env(i, seed).map_err(to_py)
    }

    /// The observation row of environment `i` (new float32 array).
    fn observation<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray1<f32>>> {
        self.check_index(i)?;
        let mut row = vec![0f32; self.inner.width()];
        self.inner.write_row(i, &mut row);
        Ok(PyArray1::from_vec(py, row))
    }

    /// The measured reading `(x, x_dot, theta, theta_dot)` of environment `i`
    /// (float64, before any observer), as the rig would report it.
    fn reading(&self, i: usize) -> PyResult<(f64, f64, f64, f64)> {
        self.check_index(i)?;
        let r = self.inner.batch().observation(i);
        Ok((r[0], r[1], r[2], r[3]))
    }

    /// True state `(x, x_dot, theta, theta_dot)` of environment `i`.
    fn state(&self, i: usize) -> PyResult<(f64, f64, f64, f64)> {
        self.check_index(i)?;
        let s = self.inner.batch().state(i);
        Ok((s.x_m, s.x_dot_m_s, s.theta_rad, s.theta_dot_rad_s))
    }

    /// True states of every environment, a new (N, 4) float64 array.
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = (0..self.n()).map(|i| self.inner.batch().state(i).to_array().to_vec()).collect();
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    /// The commands that reached the motors in the last period, a new (N,) array (A / V / N).
    fn applied_all<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, (0..self.n()).map(|i| self.inner.batch().slot(i).applied).collect())
    }

    /// Overwrites the true state of environment `i`.
    fn set_state(&mut self, i: usize, s: [f64; 4]) -> PyResult<()> {
        self.inner.set_state(i, env_core::State::from_array(s)).map_err(to_py)
    }

    /// The command that reached the motor in the last period (A / V / N).
    fn applied(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.batch().slot(i).applied)
    }

    /// Control periods since environment `i`'s reset.
    fn steps(&self, i: usize) -> PyResult<u64> {
        self.check_index(i)?;
        Ok(self.inner.batch().slot(i).steps)
    }

    /// Time since environment `i`'s reset, s.
    fn time_s(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.time_s(i))
    }

    /// Amplifier limit of environment `i` in command units (inf when saturation is off).
    fn amp_limit(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.batch().slot(i).model.amp.limit)
    }

    /// Soft-limit position of environment `i`, m (inf when the effect is off).
    fn soft_limit_m(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.batch().slot(i).model.soft_limit_m)
    }

    /// Hard-stop position (rail end) of environment `i`, m.
    fn rail_half_length_m(&self, i: usize) -> PyResult<f64> {
        self.check_index(i)?;
        Ok(self.inner.batch().slot(i).model.rail_half_length_m)
    }

    /// Adds `delta_theta_dot_rad_s` to environment `i`'s angular velocity now.
    fn kick(&mut self, i: usize, delta_theta_dot_rad_s: f64) -> PyResult<()> {
        self.inner.kick(i, delta_theta_dot_rad_s).map_err(to_py)
    }
}

/// The cause code's name (None while running).
fn cause_name(code: u8) -> Option<&'static str> {
    [Cause::Angle, Cause::SoftLimit, Cause::TimeLimit].into_iter().find(|c| *c as u8 == code).map(|c| c.as_str())
}

/// The cause names by code, for the vector env's info arrays: `[None, "angle", "soft_limit", "time_limit"]`.
#[pyfunction]
pub(crate) fn cause_names() -> Vec<Option<&'static str>> {
    (0..=3).map(cause_name).collect()
}

