//! Bindings of the `rig` crate: deploy a Python policy (a stable-baselines3
//! model's `predict`, or any callable) on a rig through the same 200 Hz loop
//! the `cartpend-rig` binary uses. The loop runs in Rust with the GIL
//! released; each cycle takes the GIL only to call the policy. And the same
//! loop driven one step at a time, for `cartpend.RigEnv`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use env_core::Profile;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use numpy::{PyArray1, PyReadonlyArray2};

use rig::{deploy, summary, ControllerPolicy, DeployOptions, Event, MlpPolicy, Policy, RunReport, Session, SessionOptions, StartupMode, StopReason};

use crate::errors::to_py;
use crate::profile_py::PyProfile;

/// A rig error raised as `ValueError` (a bad argument, profile or policy
/// file), with the rig's text.

/// A Python callable `f([x, x_dot, theta, theta_dot]) -> command (A or V)`.
struct PyPolicy {
    f: Py<PyAny>,
    name: String,
    range_rad: f64,
    stop: Arc<AtomicBool>,
}

impl Policy for PyPolicy {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        Python::attach(|py| {
            // Ctrl-C arrives as a Python signal: stop the run safely.
            if py.check_signals().is_err() {
                self.stop.store(true, Ordering::Relaxed);
                return 0.0;
            }
            match self.f.call1(py, (obs.to_vec(),)).and_then(|r| r.extract::<f64>(py)) {
                Ok(u) => u,
                Err(e) => {
                    // A failing policy is a non-finite output: the loop stops safely.
                    e.print(py);
                    f64::NAN
                }
            }
        })
    }

    fn name(&self) -> String {
        self.name.clone()
    }

    fn operating_range_rad(&self) -> f64 {
        self.range_rad
    }
}

// ---------------------------------------------------------------- exported MLP

/// An exported stable-baselines3 MLP policy (`cartpend export`), evaluated in
/// Rust: what `cartpend deploy` runs in the loop. Exposed to Python so tests
/// can compare it with SB3's `predict` and `deploy_policy` can run it.
#[pyclass(name = "MlpPolicy", module = "cartpend._core")]
struct PyMlpPolicy {
    inner: MlpPolicy,
}

#[pymethods]
impl PyMlpPolicy {
    /// Loads and checks the policy file at `path`, for a rig described by
    /// `profile` (built-in name or TOML path: the estimator's model).
    #[new]
    #[pyo3(signature = (path, profile="report-rig"))]
    fn new(path: PathBuf, profile: &str) -> PyResult<Self> {
        // `for_rig` refuses a policy of the other drive: its estimator would run the wrong model
        Ok(PyMlpPolicy { inner: MlpPolicy::for_rig(&path, profile).map_err(to_py)? })
    }

    /// Loads and checks the policy file at `path` for a rig of `profile` (a
    /// `Profile`: the estimator's model and the drive, which must be the policy's).
    #[staticmethod]
    fn for_profile(path: PathBuf, profile: PyRef<'_, PyProfile>) -> PyResult<Self> {
        let model = env_core::Model::from_profile(&profile.inner).map_err(to_py)?;
        let inner = MlpPolicy::from_path(&path, &model).map_err(to_py)?;
        inner.check_model(&model).map_err(|e| to_py(rig::Error::Policy(format!("policy file {}: {e}", path.display()))))?;
        Ok(PyMlpPolicy { inner })
    }

    /// Starts a run: the next `act` primes the observer with its reading.
    fn reset(&mut self) {
        self.inner.reset()
    }

    /// The observation the last `act` fed the network (before normalisation).
    fn last_observation(&self) -> Vec<f32> {
        self.inner.last_observation().to_vec()
    }

    /// The command (A or V) for a measured reading `[x, x_dot, theta, theta_dot]`,
    /// as the 200 Hz loop gets it.
    fn act(&mut self, reading: [f64; 4]) -> f64 {
        self.inner.act(&reading)
    }

    /// The env's actions (what SB3's `predict(obs, deterministic=True)` gives)
    /// for a batch of env observations, shape `(n, obs_width)`, float32.
    fn actions<'py>(&mut self, py: Python<'py>, obs: PyReadonlyArray2<'py, f32>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let a = obs.as_array();
        let mut row = vec![0f32; a.ncols()];
        let mut out = Vec::with_capacity(a.nrows());
        for r in a.rows() {
            row.iter_mut().zip(r.iter()).for_each(|(d, s)| *d = *s);
            out.push(self.inner.action_for_obs(&row).map_err(to_py)?);
        }
        Ok(PyArray1::from_vec(py, out))
    }

    /// Times `n` calls of `act` in Rust (each on a reading drawn near upright),
    /// GIL released: the policy's own share of the loop's command latency.
    /// Returns p50, p99, max (us), n, over_100us.
    #[pyo3(signature = (n=10_000))]
    fn time_act<'py>(&mut self, py: Python<'py>, n: usize) -> PyResult<Bound<'py, PyDict>> {
        if n == 0 {
            return Err(PyValueError::new_err("n: must be >= 1"));
        }
        let inner = &mut self.inner;
        let s = py.detach(|| {
            let mut s = rig::Samples { us: Vec::with_capacity(n) };
            let mut sink = 0.0;
            for k in 0..n {
                let f = (k % 97) as f64 / 97.0 - 0.5;
                let r = [0.1 * f, 0.5 * f, 0.2 * f, 2.0 * f];
                let t0 = std::time::Instant::now();
                sink += inner.act(std::hint::black_box(&r));
                s.push(t0.elapsed().as_secs_f64() * 1e6);
            }
            std::hint::black_box(sink);
            s
        });
        samples_dict(py, &s)
    }

    /// Checks the policy can drive the rig of `profile` (built-in name or TOML path).
    fn check_profile(&self, profile: &str) -> PyResult<()> {
        let prof = rig::load_profile(profile).map_err(to_py)?;
        let model = env_core::Model::from_profile(&prof).map_err(to_py)?;
        self.inner.check_model(&model).map_err(to_py)
    }

    #[getter]
    fn obs_width(&self) -> usize {
        self.inner.obs_width()
    }

    #[getter]
    fn actuation(&self) -> String {
        self.inner.actuation().to_string()
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name()
    }

    #[getter]
    fn operating_range_rad(&self) -> f64 {
        self.inner.operating_range_rad()
    }
}

/// A benchmark's policy: `measured` runs every cycle (its time is the
/// command latency), `sent`'s command goes to the rig, so the run lasts
/// whatever `measured`'s skill.
struct Shadowed {
    measured: Box<dyn Policy>,
    sent: ControllerPolicy,
}

impl Policy for Shadowed {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        let u = self.measured.act(obs);
        let v = self.sent.act(obs);
        // A failing measured policy still stops the run.
        if u.is_finite() { v } else { u }
    }
    fn answer_was_late(&self) -> bool {
        self.measured.answer_was_late()
    }
    fn reset(&mut self) {
        self.measured.reset();
        self.sent.reset();
    }
    fn name(&self) -> String {
        format!("{} (sending {})", self.measured.name(), self.sent.name())
    }
    fn operating_range_rad(&self) -> f64 {
        self.measured.operating_range_rad()
    }
}

/// The policy a deployment runs: an exported MLP (checked against the rig's
/// profile) or a Python callable; optionally shadowed by a controller.
fn loop_policy(
    py: Python<'_>,
    policy: Py<PyAny>,
    name: &str,
    range_rad: f64,
    profile: &str,
    send_controller: Option<&str>,
    stop: &Arc<AtomicBool>,
) -> PyResult<Box<dyn Policy>> {
    let p: Box<dyn Policy> = if let Ok(m) = policy.bind(py).cast::<PyMlpPolicy>() {
        let m = m.borrow();
        m.check_profile(profile)?;
        Box::new(rig::WithRange { inner: Box::new(m.inner.clone()), range_rad })
    } else if policy.bind(py).is_callable() {
        Box::new(PyPolicy { f: policy, name: name.to_string(), range_rad, stop: stop.clone() })
    } else {
        return Err(PyValueError::new_err(
            "policy: must be callable: f([x, x_dot, theta, theta_dot]) -> command, or a cartpend._core.MlpPolicy",
        ));
    };
    let Some(c) = send_controller else { return Ok(p) };
    let controller = baselines::controllers::ReportCase::ALL
        .iter()
        .find(|k| k.name() == c)
        .ok_or_else(|| PyValueError::new_err(format!("send_controller: unknown controller {c:?}")))?
        .controller();
    Ok(Box::new(Shadowed { measured: p, sent: ControllerPolicy { controller: Box::new(controller), range_rad } }))
}

/// p50, p99, max, n and the count over 100 us of a set of timing samples (us).
fn samples_dict<'py>(py: Python<'py>, s: &rig::Samples) -> PyResult<Bound<'py, PyDict>> {
    let sum = s.summary();
    let t = PyDict::new(py);
    t.set_item("p50", sum.p50)?;
    t.set_item("p99", sum.p99)?;
    t.set_item("max", sum.max)?;
    t.set_item("n", sum.n)?;
    t.set_item("over_100us", s.count_above(100.0))?;
    Ok(t)
}

/// A run's timing figures into `out`: `period_error_us` and `command_latency_us`.
fn timing_items(out: &Bound<'_, PyDict>, r: &RunReport) -> PyResult<()> {
    out.set_item("period_error_us", samples_dict(out.py(), &r.period_error)?)?;
    out.set_item("command_latency_us", samples_dict(out.py(), &r.compute)?)?;
    Ok(())
}

/// Runs `policy` (a Python callable, or an exported `MlpPolicy`, which runs
/// with no Python in the loop) on the rig at `rig_url` for `seconds`; returns
/// the report as a dict. `send_controller` (benchmarks): run the policy every
/// cycle but send that Table 7 controller's commands. `live`: stream the
/// run to Foxglove from a WebSocket server at this `ADDR:PORT` (`--live`).
#[pyfunction]
#[pyo3(signature = (rig_url, seconds, log_path, policy, name="python-policy", range_rad=0.5, profile="report-rig", status_every_s=0.5, startup=false, homing="switches", encoder_zero_counts=None, sensor_timeout_periods=None, max_misses=None, rt_priority=None, send_controller=None, key=None, unsigned=false, live=None))]
#[allow(clippy::too_many_arguments)]
fn deploy_policy<'py>(
    py: Python<'py>,
    rig_url: &str,
    seconds: f64,
    log_path: PathBuf,
    policy: Py<PyAny>,
    name: &str,
    range_rad: f64,
    profile: &str,
    status_every_s: f64,
    startup: bool,
    homing: &str,
    encoder_zero_counts: Option<&Bound<'py, PyAny>>,
    sensor_timeout_periods: Option<&Bound<'py, PyAny>>,
    max_misses: Option<&Bound<'py, PyAny>>,
    rt_priority: Option<&Bound<'py, PyAny>>,
    send_controller: Option<&str>,
    key: Option<PathBuf>,
    unsigned: bool,
    live: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    if !seconds.is_finite() || seconds <= 0.0 {
        return Err(PyValueError::new_err(format!("seconds: must be > 0, got {seconds}")));
    }
    if !range_rad.is_finite() || range_rad <= 0.0 {
        return Err(PyValueError::new_err(format!("range_rad: must be > 0, got {range_rad}")));
    }
    // None: the deployment's default (DeployOptions::new).
    let defaults = DeployOptions::new(rig_url, seconds, log_path.clone());
    let encoder_zero_counts = int_field("encoder_zero_counts", encoder_zero_counts, defaults.encoder_zero_counts, i64::MIN, i64::MAX)?;
    let sensor_timeout_periods =
        int_field("sensor_timeout_periods", sensor_timeout_periods, defaults.sensor_timeout_periods.into(), 0, u32::MAX.into())? as u32;
    let max_misses = int_field("max_misses", max_misses, defaults.max_misses.into(), 0, u32::MAX.into())? as u32;
    let rt_priority = int_field("rt_priority", rt_priority, defaults.rt_priority.into(), i32::MIN.into(), i32::MAX.into())? as i32;
    let stop = Arc::new(AtomicBool::new(false));
    let p = loop_policy(py, policy, name, range_rad, profile, send_controller, &stop)?;
    let mut opts = DeployOptions::new(rig_url, seconds, log_path);
    opts.profile = profile.to_string();
    opts.status_every_s = status_every_s;
    opts.startup = startup;
    opts.homing = homing.parse().map_err(to_py)?;
    opts.encoder_zero_counts = encoder_zero_counts;
    opts.sensor_timeout_periods = sensor_timeout_periods;
    opts.max_misses = max_misses;
    opts.rt_priority = rt_priority;
    opts.key = key;
    opts.unsigned = unsigned;
    opts.live = live;
    let say = |line: &str| Python::attach(|py| {
        let _ = py.import("builtins").and_then(|b| b.getattr("print")).and_then(|f| f.call1((line,)));
    });
    let d = deploy_watching_signals(py, &opts, p, stop, &say).map_err(to_py)?;
    let r = &d.report;
    let out = PyDict::new(py);
    out.set_item("reason", r.reason().to_string())?;
    out.set_item("safety_stop", r.reason().is_safety_stop())?;
    out.set_item("cycles", r.cycles)?;
    out.set_item("log_records", d.log_records)?;
    out.set_item("deadline_misses", r.deadline_misses)?;
    timing_items(&out, r)?;
    out.set_item("max_abs_x_m", r.max_abs_x_m)?;
    out.set_item("max_abs_theta_rad", r.max_abs_theta_rad)?;
    out.set_item("summary", summary(&d))?;
    Ok(out)
}

/// `value` as an integer in [low, high], or a ValueError naming `field`
/// (pyo3's own conversion raises a bare OverflowError that names nothing).
/// The type's range only: the deployment's own checks then give the field's.
fn int_field(field: &str, value: Option<&Bound<'_, PyAny>>, default: i64, low: i64, high: i64) -> PyResult<i64> {
    let Some(value) = value else { return Ok(default) };
    let refuse = || PyValueError::new_err(format!("{field}: must be an integer in [{low}, {high}], got {value}"));
    let n: i128 = value.extract().map_err(|_| refuse())?;
    if n < i128::from(low) || n > i128::from(high) {
        return Err(refuse());
    }
    Ok(n as i64)
}

/// Runs [`deploy`] on a thread of its own while this (Python's main) thread
/// checks for Ctrl-C every [`SIGNAL_SLICE`]: a Rust policy never enters
/// Python, so nothing else would notice it. A signal stops the run safely.
fn deploy_watching_signals(
    py: Python<'_>,
    opts: &DeployOptions,
    policy: Box<dyn Policy>,
    stop: Arc<AtomicBool>,
    say: &(dyn Fn(&str) + Sync),
) -> rig::Result<rig::Deployment> {
    let flag = stop.clone();
    std::thread::scope(|s| {
        let h = s.spawn(|| deploy(opts, policy, stop, say));
        while !h.is_finished() {
            py.detach(|| std::thread::sleep(SIGNAL_SLICE));
            if py.check_signals().is_err() {
                flag.store(true, Ordering::Relaxed);
            }
        }
        h.join().map_err(|_| rig::Error::System("the deployment panicked".into()))?
    })
}

// ---------------------------------------------------------------- step-wise session

/// A rig driven step by step (what `cartpend.RigEnv` runs on): the 200 Hz
/// loop, its safety stops and its logs run in Rust on their own thread;
/// `step` hands one command to the loop and waits, with the GIL released,
/// for the next observation. Ctrl-C stops the loop safely (command zeroed,
/// motor disabled) and is then raised as `KeyboardInterrupt`.
#[pyclass(name = "RigSession", module = "cartpend._core")]
struct PyRigSession {
    inner: Mutex<Session>,
}

/// How long one wait lasts before Python's signals are checked, s.
const SIGNAL_SLICE: Duration = Duration::from_millis(20);

/// What a wait for the loop produced.
enum Next {
    Obs([f64; 4], f64, bool),
    Ended(Box<RunReport>, PathBuf, u64),
}

/// A session call's error as Python sees it, by its kind: a bad value the
/// caller passed (`rig::Error::Config`, e.g. a non-finite command) is a
/// `ValueError`; anything else (no observation waiting, no episode running,
/// the rig unreachable, the loop's thread gone) a `RuntimeError`.

impl PyRigSession {
    /// Waits for the next observation or the end, checking signals; stage
    /// lines go to `on_stage`.
    fn wait(&self, py: Python<'_>, on_stage: Option<&Bound<'_, PyAny>>) -> PyResult<Next> {
        let mut interrupted: Option<PyErr> = None;
        loop {
            let ev = py.detach(|| lock(&self.inner).next_event(SIGNAL_SLICE)).map_err(to_py)?;
            // Every time round, not only on a quiet slice: events come every
            // period, and a signal left for later would be raised in the
            // caller's Python code, away from the loop it must stop.
            if interrupted.is_none() {
                if let Err(e) = py.check_signals() {
                    lock(&self.inner).interrupt();
                    interrupted = Some(e);
                }
            }
            match ev {
                None => {}
                Some(Event::Stage(st)) => {
                    if let Some(f) = on_stage {
                        f.call1((format!("{st:?}"), st.describe()))?;
                    }
                }
                Some(Event::Observation { obs, t_s, previous_late, .. }) => {
                    if interrupted.is_none() {
                        return Ok(Next::Obs(obs, t_s, previous_late));
                    }
                    // Interrupted: let the loop see its stop flag; this cycle gets no answer.
                }
                Some(Event::Ended { report, log_path, log_records }) => {
                    if let Some(e) = interrupted {
                        return Err(e);
                    }
                    return Ok(Next::Ended(report, log_path, log_records));
                }
                Some(Event::Failed(msg)) => {
                    if let Some(e) = interrupted {
                        return Err(e);
                    }
                    // The episode's thread reports its failure as text.
                    return Err(PyRuntimeError::new_err(msg));
                }
            }
        }
    }
}

fn lock(m: &Mutex<Session>) -> std::sync::MutexGuard<'_, Session> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The end of an episode as a dict: why, how the env should read it, timing, log.
fn ended_dict<'py>(py: Python<'py>, r: &RunReport, log_path: &Path, log_records: u64) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let reason = r.reason();
    let kind = match reason {
        StopReason::Completed => "completed",
        // The task's own end: the same conditions as the simulated env's termination.
        StopReason::SoftLimit { .. } | StopReason::AngleOutOfRange { .. } => "terminated",
        _ => "fault",
    };
    out.set_item("kind", kind)?;
    out.set_item("reason", reason.to_string())?;
    out.set_item("final_obs", r.final_obs.to_vec())?;
    out.set_item("cycles", r.cycles)?;
    out.set_item("frames_lost", r.frames_lost)?;
    out.set_item("bad_frames", r.bad_frames)?;
    out.set_item("deadline_misses", r.deadline_misses)?;
    timing_items(&out, r)?;
    out.set_item("log_path", log_path.to_string_lossy().to_string())?;
    out.set_item("log_records", log_records)?;
    Ok(out)
}

#[pymethods]
impl PyRigSession {
    #[new]
    #[pyo3(signature = (rig_url, log_dir, episode_s, range_rad, in_range_rad, profile=None, profile_name="report-rig", policy_name="cartpend.RigEnv", startup="full", homing="switches", encoder_zero_counts=0, action_timeout_s=0.002, soft_limit_m=0.5, sensor_timeout_periods=3, max_misses=5, rt_priority=80, key=None, unsigned=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        rig_url: &str,
        log_dir: PathBuf,
        episode_s: f64,
        range_rad: f64,
        in_range_rad: Option<f64>,
        profile: Option<PyRef<'_, PyProfile>>,
        profile_name: &str,
        policy_name: &str,
        startup: &str,
        homing: &str,
        encoder_zero_counts: i64,
        action_timeout_s: f64,
        soft_limit_m: f64,
        sensor_timeout_periods: u32,
        max_misses: u32,
        rt_priority: i32,
        key: Option<PathBuf>,
        unsigned: bool,
    ) -> PyResult<Self> {
        if !(soft_limit_m.is_finite() && soft_limit_m > 0.0) {
            return Err(PyValueError::new_err(format!("soft_limit_m: must be > 0 m, got {soft_limit_m}")));
        }
        let profile = profile.map_or_else(Profile::report_rig, |p| p.inner.clone());
        // The host's model is the profile's nominal values, never a draw of its
        // `[randomize]` table (as `cartpend deploy`).
        let model = rig::deployable_model(&profile).map_err(to_py)?;
        if sensor_timeout_periods == 0 {
            return Err(PyValueError::new_err("sensor_timeout_periods: must be >= 1"));
        }
        let mut o = SessionOptions::new(rig_url, episode_s, log_dir);
        o.profile_name = profile_name.to_string();
        o.policy_name = policy_name.to_string();
        o.range_rad = range_rad;
        o.in_range_rad = in_range_rad;
        o.startup = startup.parse::<StartupMode>().map_err(to_py)?;
        o.startup_config.homing = homing.parse().map_err(to_py)?;
        o.startup_config.encoder_zero_counts = encoder_zero_counts;
        o.action_timeout_s = action_timeout_s;
        o.host.soft_limit_m = soft_limit_m;
        o.host.sensor_timeout_periods = sensor_timeout_periods;
        o.host.max_consecutive_misses = max_misses;
        o.host.realtime_priority = rt_priority;
        o.key = key;
        o.unsigned = unsigned;
        let s = Session::open(model, o).map_err(to_py)?;
        Ok(PyRigSession { inner: Mutex::new(s) })
    }

    /// Ends a running episode (safely), brings the rig to a start (start-up
    /// stages are passed to `on_stage(name, description)`), and returns the first
    /// observation: `(obs [x, x_dot, theta, theta_dot], t_s)`.
    #[pyo3(signature = (on_stage=None))]
    fn reset(&self, py: Python<'_>, on_stage: Option<Bound<'_, PyAny>>) -> PyResult<(Vec<f64>, f64)> {
        py.detach(|| lock(&self.inner).start_episode()).map_err(to_py)?;
        match self.wait(py, on_stage.as_ref())? {
            Next::Obs(obs, t_s, _) => Ok((obs.to_vec(), t_s)),
            Next::Ended(r, ..) => Err(PyRuntimeError::new_err(format!("the episode ended before its first observation: {}", r.reason()))),
        }
    }

    /// Sends `command` (A or V) for the pending observation and waits for
    /// the next: `(obs, t_s, late, ended)`, where `late` says the previous
    /// command came too late (the loop held the one before) and `ended` is
    /// None or a dict (kind "completed" | "terminated" | "fault", reason,
    /// final_obs, timing, log_path).
    fn step<'py>(&self, py: Python<'py>, command: f64) -> PyResult<(Vec<f64>, f64, bool, Option<Bound<'py, PyDict>>)> {
        lock(&self.inner).act(command).map_err(to_py)?;
        match self.wait(py, None)? {
            Next::Obs(obs, t_s, late) => Ok((obs.to_vec(), t_s, late, None)),
            Next::Ended(r, path, n) => {
                let d = ended_dict(py, &r, &path, n)?;
                Ok((r.final_obs.to_vec(), f64::NAN, false, Some(d)))
            }
        }
    }

    /// Stops a running episode safely and waits for its loop to end.
    fn close(&self, py: Python<'_>) {
        py.detach(|| lock(&self.inner).end_episode());
    }

    #[getter]
    fn running(&self) -> bool {
        lock(&self.inner).is_running()
    }

    /// How the link is secured: `link: signed (HMAC-SHA256, key fingerprint ...)`
    /// or `link: UNSIGNED: ...`.
    #[getter]
    fn security(&self) -> String {
        lock(&self.inner).security().to_string()
    }

    /// `(encoder_zero_counts, angle_offset_rad)` once a start-up found them.
    #[getter]
    fn calibration(&self) -> Option<(i64, f64)> {
        lock(&self.inner).calibration().map(|c| (c.encoder_zero_counts, c.angle_offset_rad))
    }
}

/// The peer of the loop's timing figures: a bare 200 Hz loop with the
/// loop's waits and no I/O for `seconds`, on its own thread with the GIL
/// released. Returns p50, p99, max of the period error (us), n, and how many
/// cycles were later than 100 us (`over_100us`) and 1 ms (`over_1ms`).
#[pyfunction]
#[pyo3(signature = (seconds, period_s=0.005, rt_priority=80))]
fn timer_probe<'py>(py: Python<'py>, seconds: f64, period_s: f64, rt_priority: i32) -> PyResult<Bound<'py, PyDict>> {
    if !(seconds.is_finite() && seconds > 0.0) {
        return Err(PyValueError::new_err(format!("seconds: must be > 0, got {seconds}")));
    }
    if !(period_s.is_finite() && period_s > 0.0 && period_s <= 1.0) {
        return Err(PyValueError::new_err(format!("period_s: must be in (0, 1] s, got {period_s}")));
    }
    let s = py.detach(|| rig::timer_probe(seconds, Duration::from_secs_f64(period_s), rt_priority));
    let out = samples_dict(py, &s)?;
    out.set_item("over_1ms", s.count_above(1000.0))?;
    Ok(out)
}

/// Refuses `profile` as a deployment would (`rig::deployable_model`), with
/// the field and its range: what `cartpend profile check` says.
#[pyfunction]
fn check_rig_profile(profile: PyRef<'_, PyProfile>) -> PyResult<()> {
    rig::deployable_model(&profile.inner).map(|_| ()).map_err(to_py)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRigSession>()?;
    m.add_class::<PyMlpPolicy>()?;
    m.add_function(wrap_pyfunction!(timer_probe, m)?)?;
    m.add_function(wrap_pyfunction!(deploy_policy, m)?)?;
    m.add_function(wrap_pyfunction!(check_rig_profile, m)?)?;
    Ok(())
}
