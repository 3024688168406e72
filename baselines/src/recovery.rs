//! Critical recovery (report 4.2.3): the largest initial angle, other states
//! zero, from which a controller brings the pendulum back within the soft limit.

use env_core::{InitialState, Profile, Scenario};

use crate::controllers::Controller;
use crate::rollout;

/// Seconds a recovery is given.
pub const RECOVERY_S: f64 = 10.0;
/// The pendulum counts as recovered when it stays within this angle over the
/// last second, rad (wide enough for the limit cycles friction causes).
pub const RECOVERED_RAD: f64 = 0.2;

/// Whether `controller` recovers from `theta0` on `profile`: never past the
/// soft limit, never fallen, and within [`RECOVERED_RAD`] over the last second.
pub fn recovers(profile: &Profile, make: &dyn Fn() -> Box<dyn Controller>, theta0_rad: f64, seed: u64) -> bool {
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, theta0_rad, 0.0]), kicks: vec![] };
    let mut c = make();
    let Ok(tr) = rollout::run(profile, &sc, c.as_mut(), RECOVERY_S, seed) else { return false };
    let limit = profile.get("effects.soft_limit.soft_limit_m").unwrap_or(0.5);
    let inside = tr.state.iter().all(|s| s[0].abs() < limit && s[2].abs() < crate::metrics::FALLEN_RAD);
    let tail = &tr.state[tr.state.len().saturating_sub(200)..];
    inside && tail.iter().all(|s| s[2].abs() < RECOVERED_RAD)
}

/// Largest recovering angle in `[0, hi_rad]` to `tol_rad`, by bisection
/// (recovery is taken to be monotone in the angle), or 0 if even a tiny angle fails.
pub fn critical_angle(profile: &Profile, make: &dyn Fn() -> Box<dyn Controller>, hi_rad: f64, tol_rad: f64, seed: u64) -> f64 {
    let (mut lo, mut hi) = (0.0, hi_rad);
    if recovers(profile, make, hi, seed) {
        return hi;
    }
    if !recovers(profile, make, tol_rad, seed) {
        return 0.0;
    }
    while hi - lo > tol_rad {
        let mid = 0.5 * (lo + hi);
        if recovers(profile, make, mid, seed) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}
