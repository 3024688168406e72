//! The data against the rig they claim to come from: commands beyond the
//! amplifier, a cart answering the command the wrong way round, x beyond
//! the rail, columns that look swapped, units that look wrong.
//!
//! Why here and not in the reader: the reader ([`crate::data`]) knows
//! only what no rig can produce (|u| > 1000, |x| > 10 m); whether 517 A or
//! 3.14 m is plausible depends on the profile (a 12 A amplifier, a 0.77 m
//! half rail). Without these checks such a log was fitted as it came: a
//! command in the wrong unit named viscous friction and a dead zone at its
//! bound, a flipped command named a dead zone, swapped x and theta were
//! accepted, and `warnings` stayed empty (issue 36, item 6).
//!
//! Errors stop `cartpend-sysid fit` (`--allow-implausible` turns them into
//! warnings); warnings go into `summary.json` and `report.md`.

use env_core::effects::kinds;
use env_core::{Actuation, Model, Profile};

use crate::data::{correlation, Log, MAX_ABS_THETA_RAD};

/// A command beyond this many times the amplifier's limit is an error: a
/// unit or scale error (517 A on a 12 A amplifier is x100, a percent or
/// cA), not a measurement. Between the limit and this: a warning (the
/// amplifier clips there; a logged set-point may exceed it).
pub const COMMAND_LIMIT_FACTOR: f64 = 1.5;
/// Room beyond the rail's half-length before |x| is an error, m (the
/// encoder's zero may sit a little off the rail's centre).
pub const RAIL_ROOM_M: f64 = 0.1;
/// A (partial) correlation of the command with the cart's acceleration
/// below this is an error: the cart answers the command the wrong way
/// round (u's sign flipped, or the drive's). Measured on the reference
/// engine, seeds 1-3: 0.55-0.58 open loop, 0.26-0.27 balancing on the
/// current drive, 0.16 balancing on the voltage drive; flipped, the
/// negatives. A stuck cart lowers it towards 0, never below.
pub const WRONG_SIGN_CORRELATION: f64 = -0.1;
/// Smoothing half-width of the acceleration estimate, samples (50 ms at
/// 200 Hz): longer than a delay of a few samples and an amplifier lag,
/// shorter than a pulse.
const ACCEL_HALF_WIDTH: usize = 10;

/// What the checks found: errors (not a log of this rig as it stands) and
/// warnings (doubts worth a look), one line each naming the column.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plausibility {
    pub errors: Vec<String>,
    pub warnings: Vec<String>,
}

/// Checks `log` against the rig of `nominal`.
pub fn check(log: &Log, nominal: &Profile) -> Plausibility {
    let mut p = Plausibility::default();
    command_range(log, nominal, &mut p);
    let swapped = swapped_columns(log, nominal, &mut p);
    if !swapped {
        rail_range(log, nominal, &mut p);
        if let Some(r) = response_correlation(log, nominal) {
            if r < WRONG_SIGN_CORRELATION {
                p.errors.push(format!(
                    "column \"u\": the cart accelerates against the command (correlation of u with the cart's acceleration {r:.2}, below {WRONG_SIGN_CORRELATION}; a healthy log is positive): is u's sign flipped, or the motor's wiring?"
                ));
            }
        }
    }
    p
}

/// The amplifier's limit of `p` in its command unit and that unit's name
/// (infinite for a force command).
fn command_limit(p: &Profile) -> (f64, &'static str) {
    let s = p.values::<kinds::Saturation>();
    match p.actuation {
        Actuation::Current => (s.max_current_a, "A"),
        Actuation::Voltage => (s.max_voltage_v, "V"),
        Actuation::Force => (f64::INFINITY, "N"),
    }
}

/// Commands beyond the amplifier's limit: a warning up to
/// [`COMMAND_LIMIT_FACTOR`] times it, an error (with the scale it looks
/// off by) beyond.
fn command_range(log: &Log, nominal: &Profile, p: &mut Plausibility) {
    let (limit, unit) = command_limit(nominal);
    let (i, max) = abs_max(&log.u);
    if !limit.is_finite() || max <= limit * (1.0 + 1e-9) {
        return;
    }
    let row = i + 2;
    let ratio = max / limit;
    if ratio > COMMAND_LIMIT_FACTOR {
        p.errors.push(format!(
            "column \"u\": {max:.4} {unit} at row {row} is {ratio:.1} times the amplifier's limit of {limit} {unit} (allowed up to {} {unit}): a command in another unit or scale{}?",
            COMMAND_LIMIT_FACTOR * limit,
            scale_hint(max, limit)
        ));
    } else {
        p.warnings.push(format!("column \"u\": {max:.4} {unit} at row {row} exceeds the amplifier's limit of {limit} {unit}: the model clips it there"));
    }
}

/// A guess at the scale error, from the power of ten that brings `max`
/// within `limit`.
fn scale_hint(max: f64, limit: f64) -> String {
    [(10.0, "x10"), (100.0, "x100 (a percent, cA)"), (1000.0, "x1000 (mA, mV)")]
        .iter()
        .find(|(k, _)| max / k <= limit)
        .map_or(String::new(), |(_, s)| format!(", e.g. {s}"))
}

/// x beyond the rail's half-length (plus [`RAIL_ROOM_M`]): an error, with
/// the unit it looks like (cm, mm) where dividing brings it on the rail.
fn rail_range(log: &Log, nominal: &Profile, p: &mut Plausibility) {
    let half = nominal.rig_constants().rail_half_length_m;
    let (i, max) = abs_max(&log.x_m);
    if max <= half + RAIL_ROOM_M {
        return;
    }
    let unit = [(100.0, " (in cm?)"), (1000.0, " (in mm?)")].iter().find(|(k, _)| max / k <= half).map_or("", |(_, s)| *s);
    p.errors.push(format!(
        "column \"x\": {max:.4} m at row {} is beyond the rail (allowed -{b:.2}..{b:.2} m: half-length {half} m plus {RAIL_ROOM_M} m){unit}",
        i + 2,
        b = half + RAIL_ROOM_M
    ));
}

/// x and theta swapped: x beyond the rail but within an angle's range,
/// and theta within the rail and never beyond it. Returns whether it
/// found them swapped (then the other x checks are moot).
fn swapped_columns(log: &Log, nominal: &Profile, p: &mut Plausibility) -> bool {
    let half = nominal.rig_constants().rail_half_length_m;
    let (_, x_max) = abs_max(&log.x_m);
    let (_, th_max) = abs_max(&log.theta_rad);
    let x_like_angle = x_max > half + RAIL_ROOM_M && x_max <= MAX_ABS_THETA_RAD;
    if x_like_angle && th_max <= half {
        p.errors.push(format!(
            "columns \"x\" and \"theta\" look swapped: x reaches {x_max:.3} m, beyond the rail (allowed -{b:.2}..{b:.2} m) but like an angle in rad, and theta stays within {th_max:.3}, like a position on the rail; check the header",
            b = half + RAIL_ROOM_M
        ));
        return true;
    }
    false
}

/// Index and value of the largest magnitude (NaN skipped).
fn abs_max(v: &[f64]) -> (usize, f64) {
    v.iter().enumerate().filter(|(_, x)| !x.is_nan()).fold((0, 0.0), |m, (i, x)| if x.abs() > m.1 { (i, x.abs()) } else { m })
}

/// The partial correlation of the command (times the sign of the drive's
/// gain) with the cart's acceleration, the pendulum's angular acceleration
/// and the cart's velocity held out, all smoothed over [`ACCEL_HALF_WIDTH`]
/// samples either side; `None` where a series is constant (no command, a
/// cart that never moves) or the log is too short.
///
/// Why acceleration: the command sets a force, the force an acceleration,
/// in open and closed loop alike. Why partial: while balancing, the
/// pendulum's reaction on the cart (its angular acceleration) and the
/// friction (its velocity) move with the command too, and mask it: the
/// plain correlation was 0.16 on a balancing log of the reference engine.
pub fn response_correlation(log: &Log, nominal: &Profile) -> Option<f64> {
    let w = ACCEL_HALF_WIDTH;
    let n = log.len();
    if n < 4 * w {
        return None;
    }
    let sign = Model::from_profile(nominal).map_or(1.0, |m| m.drive.gain_n_per_unit.signum());
    let h = w as f64 * log.period_s();
    let mut cols: [Vec<f64>; 4] = Default::default();
    let mut sum_u: f64 = log.u[..2 * w + 1].iter().sum();
    for k in w..n - w {
        if k > w {
            sum_u += log.u[k + w] - log.u[k - w - 1];
        }
        let (x, th) = ([log.x_m[k - w], log.x_m[k], log.x_m[k + w]], [log.theta_rad[k - w], log.theta_rad[k], log.theta_rad[k + w]]);
        let row = [sign * sum_u, (x[2] - 2.0 * x[1] + x[0]) / (h * h), (th[2] - 2.0 * th[1] + th[0]) / (h * h), (x[2] - x[0]) / (2.0 * h)];
        let filled = [k - w, k, k + w].iter().any(|&i| log.is_filled(i));
        if !filled && row.iter().all(|v| v.is_finite()) {
            cols.iter_mut().zip(row).for_each(|(c, v)| c.push(v));
        }
    }
    let [u, a, alpha, v] = cols;
    let (ru, ra) = (residual(&u, &[&alpha, &v])?, residual(&a, &[&alpha, &v])?);
    correlation(&ru, &ra)
}

/// `y` less its least-squares fit on `xs` and a constant.
fn residual(y: &[f64], xs: &[&Vec<f64>]) -> Option<Vec<f64>> {
    let n = y.len();
    let p = xs.len() + 1;
    let design = nalgebra::DMatrix::from_fn(n, p, |i, j| if j == 0 { 1.0 } else { xs[j - 1][i] });
    let yv = nalgebra::DVector::from_column_slice(y);
    let beta = design.clone().svd(true, true).solve(&yv, 1e-12).ok()?;
    Some((yv - design * beta).iter().copied().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log(u: Vec<f64>, x: Vec<f64>, theta: Vec<f64>) -> Log {
        let t = (0..u.len()).map(|i| i as f64 * 0.005).collect();
        Log { t_s: t, u, x_m: x, theta_rad: theta, ..Log::default() }
    }

    /// A cart pushed by a square wave (x = the double integral of the
    /// command): positive correlation; flipped: negative.
    #[test]
    fn the_response_sign_follows_the_command() {
        let n = 2000;
        let u: Vec<f64> = (0..n).map(|k| if (k / 200) % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let (mut v, mut x) = (0.0, 0.0);
        let xs: Vec<f64> = u.iter().map(|uk| {
            v += 0.005 * uk;
            x += 0.005 * v;
            x
        }).collect();
        let p = Profile::report_rig();
        let r = response_correlation(&log(u.clone(), xs.clone(), vec![3.14; n]), &p).unwrap();
        assert!(r > 0.8, "{r}");
        let flipped: Vec<f64> = u.iter().map(|x| -x).collect();
        let r = response_correlation(&log(flipped, xs, vec![3.14; n]), &p).unwrap();
        assert!(r < -0.8, "{r}");
        assert_eq!(response_correlation(&log(vec![0.0; n], vec![0.0; n], vec![3.14; n]), &p), None);
    }

    #[test]
    fn scale_hints_name_the_power_of_ten() {
        assert!(scale_hint(517.0, 12.0).contains("x100"));
        assert!(scale_hint(60.0, 12.0).contains("x10"));
        assert_eq!(scale_hint(1e6, 12.0), "");
    }
}
