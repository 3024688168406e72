//! The host's model of the rig: a profile by name or path, compiled to its
//! nominal [`Model`], and the checks that its limits make sense for a rig.
//! Below the host loop and the virtual rig alike: both must read a profile
//! the same way and refuse the same profiles.

use env_core::{Model, Profile};

use crate::check::above;
use crate::convert::{AmpCoding, Calibration, RawToObservation};
use crate::error::Result;

/// Loads a profile by built-in name or by path: env-core's one rule
/// ([`Profile::load`]: a path ends in `.toml` or holds a `/`), so that
/// `--profile` names the same profile here as in `cartpend` and
/// `cartpend-sysid` (this crate had its own rule, a `.toml` suffix only).
pub fn load_profile(name: &str) -> Result<Profile> {
    Ok(Profile::load(name)?)
}

/// The host's model of the rig: the profile's nominal values. Never a
/// draw of its `[randomize]` table: that is for training, and the host's
/// encoder scale, amplifier limit and period must be the rig's.
pub fn rig_model(profile: &Profile) -> Result<Model> {
    Ok(Model::from_profile(profile)?)
}

/// Where the host stops the cart: the profile's soft-limit switch, or the
/// rail's end on a rig without switches.
pub fn host_soft_limit_m(model: &Model) -> f64 {
    if model.soft_limit_m.is_finite() {
        model.soft_limit_m.min(model.rail_half_length_m)
    } else {
        model.rail_half_length_m
    }
}

/// The profile's limits make sense for a rig: a soft limit inside the rail
/// (a switch at 50 m on a 0.77 m rail never trips; one at 0 never lets the
/// motor run).
pub fn check_model(model: &Model) -> Result<()> {
    if model.soft_limit_m.is_finite() {
        above(
            "profile effects.soft_limit.soft_limit_m",
            model.soft_limit_m,
            0.0,
            model.rail_half_length_m,
            "m (inside the rail: rig.rail_half_length_m)",
        )?;
    }
    above("profile rig.control_period_s", model.period_s, 0.0, 1.0, "s")?;
    Ok(())
}

/// The host's model of `profile` after every check a deployment makes of a
/// profile before anything moves: its nominal model, its limits
/// ([`check_model`]), the amplifier's set-point coding (saturation on) and
/// the sensors' conversion. `cartpend-rig deploy`, `RigEnv` and `cartpend
/// profile check` all call it, so a profile the check passes is one a
/// deployment takes (the check said "ok" to a soft limit of 50 m, or 0,
/// and to an empty file, which deploy then refused).
pub fn deployable_model(profile: &Profile) -> Result<Model> {
    let model = rig_model(profile)?;
    check_model(&model)?;
    AmpCoding::from_model(&model)?;
    RawToObservation::new(&model, Calibration::default())?;
    Ok(model)
}
