//! The env keywords from Python into env-core's [`EnvOptions`].
//!
//! Conversion only: each keyword's Python type is checked here (a
//! `TypeError` naming the keyword and the type it needs); its value, by
//! `TaskSpec::from_options`, which names the keyword too. The names come
//! from `env_core::options::OPTIONS`, so an unknown keyword is refused with
//! the same list Python prints.

use env_core::options::{EnvOptions, ScaleOption, StartOption, OPTIONS};
use env_core::{ConfigError, Kick};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};

use crate::errors::to_py;
use crate::profile_py::{profile_from_py, type_name};

/// `value` as a float: an int, a float or a numpy scalar, not a bool.
pub(crate) fn number(field: &str, value: &Bound<'_, PyAny>) -> PyResult<f64> {
    if value.is_instance_of::<PyBool>() {
        return Err(PyTypeError::new_err(format!("{field}: must be a number, got bool")));
    }
    value.extract::<f64>().map_err(|_| PyTypeError::new_err(format!("{field}: must be a number, got {}", type_name(value))))
}

/// `value` as an int (Python's int or numpy's integers), not a bool or a float.
fn integer(field: &str, value: &Bound<'_, PyAny>) -> PyResult<i64> {
    if value.is_instance_of::<PyBool>() || !value.hasattr("__index__")? {
        return Err(PyTypeError::new_err(format!("{field}: must be an int, got {}", type_name(value))));
    }
    // An int beyond 64 bits saturates, so that the core's range check names the
    // allowed range (a bare overflow error named nothing).
    match value.extract::<i64>() {
        Ok(v) => Ok(v),
        Err(_) if value.gt(0)? => Ok(i64::MAX),
        Err(_) => Ok(i64::MIN),
    }
}

fn string(field: &str, value: &Bound<'_, PyAny>) -> PyResult<String> {
    value
        .cast::<PyString>()
        .map(|s| s.to_string())
        .map_err(|_| PyTypeError::new_err(format!("{field}: must be a string, got {}", type_name(value))))
}

/// `value` as a dict (`None`: an empty one).
fn mapping<'py>(field: &str, value: &Bound<'py, PyAny>) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
    if value.is_none() {
        return Ok(Vec::new());
    }
    let d = value.cast::<PyDict>().map_err(|_| PyTypeError::new_err(format!("{field}: must be a dict, got {}", type_name(value))))?;
    d.iter()
        .map(|(k, v)| {
            let key = k.extract::<String>().map_err(|_| PyTypeError::new_err(format!("{field}: keys must be strings, got {}", type_name(&k))))?;
            Ok((key, v))
        })
        .collect()
}

/// `value` as the items of a sequence (not a string or a dict).
fn items<'py>(field: &str, value: &Bound<'py, PyAny>, what: &str) -> PyResult<Vec<Bound<'py, PyAny>>> {
    let refuse = || PyTypeError::new_err(format!("{field}: must be {what}, got {}", short(value)));
    if value.is_instance_of::<PyString>() || value.is_instance_of::<PyDict>() {
        return Err(refuse());
    }
    value.try_iter().map_err(|_| refuse())?.map(|v| v.map_err(|_| refuse())).collect()
}

/// `value` as a `(low, high)` pair of numbers.
fn pair(field: &str, value: &Bound<'_, PyAny>) -> PyResult<(f64, f64)> {
    let v = items(field, value, "a (low, high) pair").ok().filter(|v| v.len() == 2);
    let v = v.ok_or_else(|| PyTypeError::new_err(format!("{field}: must be a (low, high) pair, got {}", short(value))))?;
    Ok((number(&format!("{field}[0]"), &v[0])?, number(&format!("{field}[1]"), &v[1])?))
}

/// A value's repr for messages, cut short.
fn short(value: &Bound<'_, PyAny>) -> String {
    let r = value.repr().map(|r| r.to_string()).unwrap_or_else(|_| type_name(value));
    if r.chars().count() > 60 { format!("{}...", r.chars().take(57).collect::<String>()) } else { r }
}

fn kicks(value: &Bound<'_, PyAny>) -> PyResult<Vec<Kick>> {
    let what = "a sequence of (time_s, delta_theta_dot_rad_s) pairs";
    let mut out = Vec::new();
    for (i, k) in items("kicks", value, what)?.iter().enumerate() {
        let field = format!("kicks[{i}]");
        let (t, d) = if let Ok(d) = k.cast::<PyDict>() {
            let get = |key: &str| d.get_item(key).ok().flatten().ok_or_else(|| PyTypeError::new_err(format!("{field}: needs the key {key:?}")));
            (get("time_s")?, get("delta_theta_dot_rad_s")?)
        } else {
            let v = items(&field, k, "a (time_s, delta_theta_dot_rad_s) pair").ok().filter(|v| v.len() == 2);
            let v = v.ok_or_else(|| PyTypeError::new_err(format!("{field}: must be a (time_s, delta_theta_dot_rad_s) pair, got {}", short(k))))?;
            (v[0].clone(), v[1].clone())
        };
        out.push(Kick { time_s: number(&format!("{field}.time_s"), &t)?, delta_theta_dot_rad_s: number(&format!("{field}.delta_theta_dot_rad_s"), &d)? });
    }
    Ok(out)
}

fn initial_state(value: &Bound<'_, PyAny>) -> PyResult<StartOption> {
    if let Ok(s) = value.cast::<PyString>() {
        return Ok(StartOption::Named(s.to_string()));
    }
    let what = "\"report\" or (low, high), each [x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]";
    let v = items("initial_state", value, what).ok().filter(|v| v.len() == 2);
    let v = v.ok_or_else(|| PyTypeError::new_err(format!("initial_state: must be {what}, got {}", short(value))))?;
    let side = |name: &str, s: &Bound<'_, PyAny>| -> PyResult<Vec<f64>> {
        let field = format!("initial_state.{name}");
        items(&field, s, "a sequence of 4 numbers")?.iter().enumerate().map(|(i, x)| number(&format!("{field}[{i}]"), x)).collect()
    };
    Ok(StartOption::Box { low: side("low", &v[0])?, high: side("high", &v[1])? })
}

fn randomize(o: &mut EnvOptions, value: &Bound<'_, PyAny>) -> PyResult<()> {
    for (path, r) in mapping("randomize", value)? {
        if path != "scale" {
            let (low, high) = pair(&format!("randomize.{path}"), &r)?;
            o.randomize.push((path, low, high));
            continue;
        }
        for (name, g) in mapping("randomize.scale", &r)? {
            let field = format!("randomize.scale.{name}");
            let g = mapping(&field, &g)?;
            if let Some((k, _)) = g.iter().find(|(k, _)| k != "factor" && k != "paths") {
                return Err(to_py(ConfigError::new(format!("{field}.{k}"), "unknown key; allowed: factor, paths")));
            }
            let get = |key: &str| g.iter().find(|(k, _)| k == key).map(|(_, v)| v.clone());
            let factor = get("factor").ok_or_else(|| PyTypeError::new_err(format!("{field}.factor: must be a (low, high) pair, got nothing")))?;
            let (low, high) = pair(&format!("{field}.factor"), &factor)?;
            let pfield = format!("{field}.paths");
            let paths = get("paths").map(|p| items(&pfield, &p, "a list of dotted parameter paths")).transpose()?.unwrap_or_default();
            let paths = paths.iter().map(|p| string(&pfield, p)).collect::<PyResult<Vec<_>>>()?;
            o.randomize_scales.push(ScaleOption { name, low, high, paths });
        }
    }
    Ok(())
}

/// One keyword into `o`; an unknown name is a `TypeError` listing the keywords.
fn set(o: &mut EnvOptions, name: &str, v: &Bound<'_, PyAny>) -> PyResult<()> {
    let opt_num = |field: &str| -> PyResult<Option<f64>> { if v.is_none() { Ok(None) } else { number(field, v).map(Some) } };
    let opt_str = |field: &str| -> PyResult<Option<String>> { if v.is_none() { Ok(None) } else { string(field, v).map(Some) } };
    match name {
        "profile" => o.profile = if v.is_none() { None } else { Some(profile_from_py("profile", v)?) },
        "observer_profile" => o.observer_profile = if v.is_none() { None } else { Some(profile_from_py("observer_profile", v)?) },
        "actuation" => o.actuation = opt_str(name)?,
        "observation" => o.observation = opt_str(name)?,
        "action_units" => o.action_units = opt_str(name)?,
        "effects" => {
            for (effect, on) in mapping("effects", v)? {
                let on = on.cast::<PyBool>().map_err(|_| PyTypeError::new_err(format!("effects.{effect}: must be True or False, got {}", short(&on))))?;
                o.effects.push((effect, on.is_true()));
            }
        }
        "params" => {
            for (path, x) in mapping("params", v)? {
                let x = number(&format!("params.{path}"), &x)?;
                o.params.push((path, x));
            }
        }
        "randomize" => randomize(o, v)?,
        "history_length" => o.history_length = if v.is_none() { None } else { Some(integer(name, v)?) },
        "max_episode_steps" => o.max_episode_steps = if v.is_none() { None } else { Some(integer(name, v)?) },
        "command_range" => o.command_range = opt_num(name)?,
        "episode_length_s" => o.episode_length_s = opt_num(name)?,
        "max_angle_rad" => o.max_angle_rad = opt_num(name)?,
        "reference_amplitude_m" => o.reference_amplitude_m = opt_num(name)?,
        "reference_period_s" => o.reference_period_s = opt_num(name)?,
        "kicks" => o.kicks = if v.is_none() { None } else { Some(kicks(v)?) },
        "initial_state" => o.initial_state = if v.is_none() { None } else { Some(initial_state(v)?) },
        _ => {
            let names: Vec<&str> = OPTIONS.iter().map(|o| o.name).collect();
            return Err(PyTypeError::new_err(format!("unknown keyword argument {name:?}; allowed: {}", names.join(", "))));
        }
    }
    Ok(())
}

/// The keywords of `kwargs` as [`EnvOptions`].
pub(crate) fn env_options(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<EnvOptions> {
    let mut o = EnvOptions::default();
    for (k, v) in kwargs.into_iter().flat_map(|d| d.iter()) {
        let name: String = k.extract()?;
        set(&mut o, &name, &v)?;
    }
    Ok(o)
}
