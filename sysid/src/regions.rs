//! Where the gap is: the residual by time window and by region of the state
//! and command, so a person can see *where* model and rig disagree (friction
//! shows at rest and at reversals, a dead zone at small commands, a limit at
//! large ones, pendulum effects at large angles).

use env_core::sensors::wrap_angle;
use serde::Serialize;

use crate::data::Log;
use crate::experiment::rms;
use crate::segment::local_fit;

/// Speed below which the cart counts as near rest, m/s (about one encoder
/// count per 30 ms).
pub const NEAR_ZERO_SPEED_M_S: f64 = 0.05;
/// Samples either side of a velocity reversal that count as "reversal": 0.1 s at 200 Hz.
pub const REVERSAL_HALF_WIDTH: usize = 20;
/// Angle from the equilibrium beyond which a sample counts as a large angle, rad.
pub const LARGE_ANGLE_RAD: f64 = 0.1;
/// Commands at or above this share of the largest command are "large".
pub const LARGE_COMMAND_SHARE: f64 = 0.6;
/// Non-zero commands at or below this share of the largest command are "small".
pub const SMALL_COMMAND_SHARE: f64 = 0.35;

/// One row of a localization table: per channel RMS residual before and after.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RegionRow {
    pub name: String,
    /// Share of the log's samples in this region.
    pub share: f64,
    pub before: Vec<f64>,
    pub after: Vec<f64>,
}

/// Boolean masks of the named regions of a log.
pub fn region_masks(log: &Log) -> Vec<(String, Vec<bool>)> {
    let n = log.len();
    let ts = log.period_s();
    let v: Vec<f64> = (0..n).map(|i| local_fit(&log.x_m, i, ts, false).1).collect();
    let umax = log.u.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    let mut median: Vec<f64> = log.theta_rad.iter().map(|t| wrap_angle(*t).abs()).collect();
    median.sort_by(|a, b| a.total_cmp(b));
    let eq = if median[n / 2] > std::f64::consts::FRAC_PI_2 { std::f64::consts::PI } else { 0.0 };
    let mut reversal = vec![false; n];
    let mut last: Option<(usize, f64)> = None;
    for (i, vi) in v.iter().enumerate() {
        if vi.abs() <= NEAR_ZERO_SPEED_M_S {
            continue;
        }
        let s = vi.signum();
        if let Some((j, sj)) = last {
            if sj != s {
                let (a, b) = (j.saturating_sub(REVERSAL_HALF_WIDTH), (i + REVERSAL_HALF_WIDTH).min(n - 1));
                reversal[a..=b].iter_mut().for_each(|r| *r = true);
            }
        }
        last = Some((i, s));
    }
    vec![
        ("all samples".into(), vec![true; n]),
        (format!("near-zero velocity (abs(v) < {NEAR_ZERO_SPEED_M_S} m/s)"), v.iter().map(|v| v.abs() < NEAR_ZERO_SPEED_M_S).collect()),
        (format!("reversals (+-{:.2} s)", REVERSAL_HALF_WIDTH as f64 * ts), reversal),
        (format!("large commands (>= {LARGE_COMMAND_SHARE} max)"), log.u.iter().map(|u| umax > 0.0 && u.abs() >= LARGE_COMMAND_SHARE * umax).collect()),
        (format!("small commands (0 < abs(u) <= {SMALL_COMMAND_SHARE} max)"), log.u.iter().map(|u| *u != 0.0 && u.abs() <= SMALL_COMMAND_SHARE * umax).collect()),
        ("no command (u = 0)".into(), log.u.iter().map(|u| *u == 0.0).collect()),
        (format!("large angles (> {LARGE_ANGLE_RAD} rad from rest)"), log.theta_rad.iter().map(|t| wrap_angle(t - eq).abs() > LARGE_ANGLE_RAD).collect()),
    ]
}

/// Masks of consecutive time windows of `window_s`.
pub fn window_masks(log: &Log, window_s: f64) -> Vec<(String, Vec<bool>)> {
    let t0 = log.t_s[0];
    let k = ((log.duration_s() / window_s).ceil() as usize).max(1);
    (0..k)
        .map(|w| {
            let (a, b) = (w as f64 * window_s, (w + 1) as f64 * window_s);
            (format!("{a:.0}-{b:.0} s"), log.t_s.iter().map(|t| (t - t0) >= a && (t - t0) < b).collect())
        })
        .collect()
}

/// The RMS residual per channel inside each mask, before and after.
pub fn localize(masks: &[(String, Vec<bool>)], before: &[Vec<f64>], after: &[Vec<f64>]) -> Vec<RegionRow> {
    let pick = |r: &[f64], m: &[bool]| -> Vec<f64> { r.iter().zip(m).filter(|(_, k)| **k).map(|(e, _)| *e).collect() };
    masks
        .iter()
        .map(|(name, m)| RegionRow {
            name: name.clone(),
            share: m.iter().filter(|k| **k).count() as f64 / m.len().max(1) as f64,
            before: before.iter().map(|r| rms(&pick(r, m))).collect(),
            after: after.iter().map(|r| rms(&pick(r, m))).collect(),
        })
        .collect()
}
