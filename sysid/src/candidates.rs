//! Candidate effects: which parameter of each catalog effect is fitted, and
//! over what range.
//!
//! Each effect is fitted by its main parameter (the one that sets its size in
//! the profile's actuation mode); the others keep their catalog values. The
//! search range is a physically plausible part of the parameter's
//! [`env_core::params::ParamSpec`] range (a 1000 N Coulomb level is valid in a
//! profile but not worth searching), clipped to that range and to the
//! profile's cross-field rules (Coulomb <= breakaway).

use env_core::{Actuation, EffectId, Profile};

/// How the search range is sampled by the coarse grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    Log,
    /// Whole numbers: every value is tried.
    Integer,
}

/// The parameter fitted for one effect.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub id: EffectId,
    /// Parameter key inside the effect (`coulomb_n`).
    pub key: &'static str,
    pub low: f64,
    pub high: f64,
    pub scale: Scale,
}

impl Candidate {
    /// Dotted profile path of the fitted parameter.
    pub fn path(&self) -> String {
        format!("effects.{}.{}", self.id.name(), self.key)
    }
}

/// The main parameter of an effect in `actuation` mode: the one whose value
/// the tests compare with the truth.
pub fn main_key(id: EffectId, actuation: Actuation) -> &'static str {
    let voltage = actuation == Actuation::Voltage;
    match id {
        EffectId::DeadZone if voltage => "dead_zone_voltage_v",
        EffectId::Saturation if voltage => "max_voltage_v",
        _ => id.spec().params[0].key,
    }
}

/// The candidate for effect `id` added to `profile`, or `None` if the
/// profile leaves no room for it. `max_abs_command` bounds the saturation
/// search: a limit above every command has no effect.
pub fn candidate(id: EffectId, profile: &Profile, max_abs_command: f64) -> Option<Candidate> {
    use EffectId::*;
    let key = main_key(id, profile.actuation);
    let coulomb = if profile.is_on(Coulomb) { profile.value(Coulomb, "coulomb_n") } else { 0.0 };
    let voltage = profile.actuation == Actuation::Voltage;
    let (low, high, scale) = match id {
        Viscous => (0.0, 30.0, Scale::Linear),
        Coulomb => {
            let cap = if profile.is_on(Stiction) { profile.value(Stiction, "breakaway_n") } else { 30.0 };
            (0.0, cap.min(30.0), Scale::Linear)
        }
        Stiction => (coulomb, (coulomb * 3.0).max(10.0), Scale::Linear),
        Stribeck => (1e-3, 0.5, Scale::Log),
        PivotDamping => (0.0, 0.05, Scale::Linear),
        DeadZone => (0.0, if voltage { 10.0 } else { 5.0 }, Scale::Linear),
        Saturation => (0.05 * max_abs_command, max_abs_command, Scale::Linear),
        Delay => (0.0, 8.0, Scale::Integer),
        AmpLag => (1e-4, 0.1, Scale::Log),
        MotorInertia => (1e-6, 1e-3, Scale::Log),
        BackEmf => (0.0, 0.3, Scale::Linear),
        AngleOffset => (-0.2, 0.2, Scale::Linear),
        SoftLimit | EncoderQuantization | AdcQuantization | SensorNoise | DerivativeFilter => return None,
    };
    let spec = profile.spec_of(&format!("effects.{}.{key}", id.name())).ok()?;
    let (low, high) = (low.max(spec.min), high.min(spec.max));
    (high > low).then_some(Candidate { id, key, low, high, scale })
}

/// `profile` with effect `id` on and its parameter `key` at `value`, or
/// `None` if that breaks a profile rule.
pub fn with_effect(profile: &Profile, id: EffectId, key: &str, value: f64) -> Option<Profile> {
    let mut p = profile.clone();
    p.set_on(id, true);
    p.set(&format!("effects.{}.{key}", id.name()), value).ok()?;
    p.validate().ok()?;
    Some(p)
}
