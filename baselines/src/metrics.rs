//! Figures of merit of a closed-loop run.

use serde::Serialize;

use crate::rollout::Trajectory;

/// The pendulum counts as fallen past this angle from upright.
pub const FALLEN_RAD: f64 = 0.8;

#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Figures {
    /// Whole run upright (|theta| < FALLEN_RAD) with |x| below the soft limit.
    pub success: bool,
    /// Time until the pendulum first falls or the cart passes the soft limit, s.
    pub time_upright_s: f64,
    /// Last time |theta| was outside the 0.05 rad band, s (the settling time).
    pub settling_time_s: f64,
    /// Largest |theta| after theta first crosses zero, rad (overshoot).
    pub overshoot_rad: f64,
    /// Mean x and theta over the last 20 % of the run (steady-state error).
    pub steady_x_m: f64,
    pub steady_theta_rad: f64,
    pub rms_theta_rad: f64,
    pub peak_command: f64,
    pub rms_command: f64,
    /// Largest |x| over the whole run, m.
    pub max_abs_x_m: f64,
    /// Largest |x| after the first 10 s (the report's +-0.25 m claim), m.
    pub max_abs_x_after_10s_m: f64,
}

/// Computes the figures from the true states of a run.
pub fn figures(tr: &Trajectory, soft_limit_m: f64) -> Figures {
    let n = tr.t_s.len().max(1);
    let th: Vec<f64> = tr.state.iter().map(|s| s[2]).collect();
    let x: Vec<f64> = tr.state.iter().map(|s| s[0]).collect();
    let failed_at = (0..tr.t_s.len()).find(|&i| th[i].abs() >= FALLEN_RAD || x[i].abs() >= soft_limit_m);
    let end_t = tr.t_s.last().copied().unwrap_or(0.0) + tr.t_s.get(1).copied().unwrap_or(0.0);
    let time_upright_s = failed_at.map(|i| tr.t_s[i]).unwrap_or(end_t);
    let settling_time_s = (0..tr.t_s.len()).rev().find(|&i| th[i].abs() > 0.05).map(|i| tr.t_s[i]).unwrap_or(0.0);
    let first_cross = (1..th.len()).find(|&i| th[i].signum() != th[0].signum());
    let overshoot_rad = first_cross.map(|i| th[i..].iter().fold(0.0f64, |m, v| m.max(v.abs()))).unwrap_or(0.0);
    let tail = n - n / 5;
    let mean = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
    let rms = |v: &[f64]| mean(&v.iter().map(|a| a * a).collect::<Vec<_>>()).sqrt();
    let after_10: Vec<f64> = tr.t_s.iter().zip(&x).filter(|(t, _)| **t >= 10.0).map(|(_, x)| x.abs()).collect();
    Figures {
        success: failed_at.is_none(),
        time_upright_s,
        settling_time_s,
        overshoot_rad,
        steady_x_m: mean(&x[tail.min(x.len())..]),
        steady_theta_rad: mean(&th[tail.min(th.len())..]),
        rms_theta_rad: rms(&th),
        peak_command: tr.command.iter().fold(0.0f64, |m, u| m.max(u.abs())),
        rms_command: rms(&tr.command),
        max_abs_x_m: x.iter().fold(0.0f64, |m, v| m.max(v.abs())),
        max_abs_x_after_10s_m: after_10.iter().fold(0.0f64, |m, v| m.max(*v)),
    }
}
