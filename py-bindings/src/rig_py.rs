//! Bindings of the `rig` crate: deploy a Python policy (a stable-baselines3
//! model's `predict`, or any callable) on a rig through the same 200 Hz loop
//! the `cartpend-rig` binary uses. The loop runs in Rust with the GIL
//! released; each cycle takes the GIL only to call the policy.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use rig::deploy::{deploy, summary, DeployOptions};
use rig::policy::Policy;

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

/// Runs `policy` on the rig at `rig_url` for `seconds`; returns the report as a dict.
#[pyfunction]
#[pyo3(signature = (rig_url, seconds, log_path, policy, name="python-policy", range_rad=0.5, profile="report-rig", status_every_s=0.5, startup=false, sensor_timeout_periods=3, max_misses=5, rt_priority=80))]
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
    sensor_timeout_periods: u32,
    max_misses: u32,
    rt_priority: i32,
) -> PyResult<Bound<'py, PyDict>> {
    if !seconds.is_finite() || seconds <= 0.0 {
        return Err(PyValueError::new_err(format!("seconds: must be > 0, got {seconds}")));
    }
    if !range_rad.is_finite() || range_rad <= 0.0 {
        return Err(PyValueError::new_err(format!("range_rad: must be > 0, got {range_rad}")));
    }
    if !policy.bind(py).is_callable() {
        return Err(PyValueError::new_err("policy: must be callable: f([x, x_dot, theta, theta_dot]) -> command"));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let p = PyPolicy { f: policy, name: name.to_string(), range_rad, stop: stop.clone() };
    let mut opts = DeployOptions::new(rig_url, seconds, log_path);
    opts.profile = profile.to_string();
    opts.status_every_s = status_every_s;
    opts.startup = startup;
    opts.sensor_timeout_periods = sensor_timeout_periods;
    opts.max_misses = max_misses;
    opts.rt_priority = rt_priority;
    let say = |line: &str| Python::attach(|py| {
        let _ = py.import("builtins").and_then(|b| b.getattr("print")).and_then(|f| f.call1((line,)));
    });
    let d = py.detach(|| deploy(&opts, Box::new(p), stop, &say)).map_err(PyValueError::new_err)?;
    let r = &d.report;
    let out = PyDict::new(py);
    out.set_item("reason", r.reason().to_string())?;
    out.set_item("safety_stop", r.reason().is_safety_stop())?;
    out.set_item("cycles", r.cycles)?;
    out.set_item("log_records", d.log_records)?;
    out.set_item("deadline_misses", r.deadline_misses)?;
    for (key, s) in [("period_error_us", r.period_error.summary()), ("command_latency_us", r.compute.summary())] {
        let t = PyDict::new(py);
        t.set_item("p50", s.p50)?;
        t.set_item("p99", s.p99)?;
        t.set_item("max", s.max)?;
        t.set_item("n", s.n)?;
        out.set_item(key, t)?;
    }
    out.set_item("max_abs_x_m", r.max_abs_x_m)?;
    out.set_item("max_abs_theta_rad", r.max_abs_theta_rad)?;
    out.set_item("summary", summary(&d))?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(deploy_policy, m)?)?;
    Ok(())
}
