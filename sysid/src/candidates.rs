//! Candidate effects: which parameter of each catalog effect is fitted, and
//! over what range.
//!
//! Each effect is fitted by its main parameter (the one that sets its size in
//! the profile's actuation mode); the others keep their catalog values. The
//! search range is the catalog entry's (`EffectSpec::search`: a physically
//! plausible part of the parameter's range; a 1000 N Coulomb level is valid
//! in a profile but not worth searching), narrowed here by what depends on
//! the profile (a breakaway lifted with Coulomb, the voltage-mode dead zone, the
//! commands the log holds) and clipped to the parameter's range.

use env_core::effects::kinds;
use env_core::{Actuation, EffectId, Profile};

pub use crate::optimize::Scale;
use crate::optimize::{Minimum, Range1, GRID_POINTS};

/// The parameter fitted for one effect.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    pub id: EffectId,
    /// Parameter key inside the effect (`coulomb_n`).
    pub key: &'static str,
    pub low: f64,
    pub high: f64,
    pub scale: Scale,
    /// `Some(value)`: the effect is already on at `value` and this candidate
    /// corrects it (a refit); `None`: the effect is missing and is added.
    pub refit_from: Option<f64>,
    /// A parameter moved in proportion with the fitted one (ratio to it):
    /// a rail friction level moves its breakaway with its sliding level, so
    /// "friction 50 % higher" is one parameter, as the rig's mu changes.
    pub tied: Option<(EffectId, &'static str, f64)>,
    /// A parameter that must stay at or above the fitted one, raised to it
    /// when the fitted value passes it: a missing Coulomb level under a
    /// breakaway already on (capping Coulomb at the breakaway left a
    /// Coulomb-only explanation out of reach, and a look-alike was named).
    pub lifts: Option<(EffectId, &'static str)>,
    /// Where the cost changes its shape inside the range, so each side is
    /// searched on its own ([`Candidate::segments`]): the breakaway a
    /// lifting Coulomb level starts to raise. With one grid over 0-30 N
    /// (1.9 N cells) a closed-loop log's Coulomb fit moved to 4.87 N and a
    /// Stribeck velocity was named beside it at its bound; searched in two
    /// segments, the part below the breakaway is gridded as finely as when
    /// Coulomb was capped there (4.78 N for 5.29 N, and nothing else named).
    pub split_at: Option<f64>,
}

impl Candidate {
    /// The search range as the ranges to search one by one: the whole
    /// range, or its two sides of [`Candidate::split_at`].
    pub fn segments(&self) -> Vec<(f64, f64)> {
        match self.split_at.filter(|&v| v > self.low && v < self.high) {
            Some(v) => vec![(self.low, v), (v, self.high)],
            None => vec![(self.low, self.high)],
        }
    }

    /// The segment `value` lies in (the lower one at the split itself).
    pub fn segment_of(&self, value: f64) -> (f64, f64) {
        let segs = self.segments();
        segs.iter().copied().find(|&(_, hi)| value <= hi).unwrap_or(segs[segs.len() - 1])
    }

    /// Whether `v` sits on the search range's ends (within 1 % of its
    /// width on the scale it is searched on; integer ranges exactly), other
    /// than at a natural zero: the true value may lie beyond, and the report
    /// must say so. [`Candidate::near_end`] widens this where the data
    /// cannot tell `v` from the end.
    pub fn at_bound(&self, v: f64) -> Option<&'static str> {
        let tol = if self.scale == Scale::Integer { 0.0 } else { 0.01 };
        self.end_within(v, tol).map(|(side, _)| side)
    }

    /// The end of the range within the coarse grid's outer cell of `v`
    /// (side and value), other than a natural zero; `None` for whole
    /// numbers, which are tried one by one. A fit there may be pushing
    /// against the range: [`bound_of`] compares its cost with the end's.
    pub fn near_end(&self, v: f64) -> Option<(&'static str, f64)> {
        if self.scale == Scale::Integer {
            return None;
        }
        self.end_within(v, 1.0 / (GRID_POINTS - 1) as f64)
    }

    /// The end within `share` of the range of `v`, in the search's unit
    /// coordinate (a log range's ends are measured in decades).
    fn end_within(&self, v: f64, share: f64) -> Option<(&'static str, f64)> {
        let z = self.range().to_unit(v);
        if z >= 1.0 - share {
            Some(("high", self.high))
        } else if z <= share && self.low > 0.0 {
            Some(("low", self.low))
        } else {
            None
        }
    }

    /// The whole search range.
    pub fn range(&self) -> Range1 {
        Range1 { low: self.low, high: self.high, scale: self.scale }
    }

    /// `profile` with this candidate's parameter at `value` (and the tied
    /// one moved with it), or `None` if that breaks a profile rule.
    pub fn apply(&self, profile: &Profile, value: f64) -> Option<Profile> {
        let mut p = profile.clone();
        p.set_on(self.id, true);
        p.set(&self.path(), value).ok()?;
        if let Some((id, key, ratio)) = self.tied {
            p.set(&format!("effects.{}.{key}", id.name()), value * ratio).ok()?;
        }
        if let Some((id, key)) = self.lifts {
            if p.value(id, key) < value {
                p.set(&format!("effects.{}.{key}", id.name()), value).ok()?;
            }
        }
        p.validate().ok()?;
        Some(p)
    }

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
    let coulomb = profile.params::<kinds::Coulomb>().coulomb_n;
    let voltage = profile.actuation == Actuation::Voltage;
    let search = id.spec().search?;
    // Coulomb <= breakaway: the breakaway is lifted with a Coulomb level that passes it.
    let lifts = (id == Coulomb && profile.is_on(Stiction)).then_some((Stiction, "breakaway_n"));
    let split_at = lifts.map(|_| profile.values::<kinds::Stiction>().breakaway_n);
    let (low, high) = match id {
        Stiction => (coulomb, (coulomb * 3.0).max(search.high)),
        DeadZone if voltage => (search.low, 2.0 * search.high),
        Saturation => (0.05 * max_abs_command, max_abs_command),
        _ => (search.low, search.high),
    };
    let scale = search.scale;
    let spec = profile.spec_of(&format!("effects.{}.{key}", id.name())).ok()?;
    let (low, high) = (low.max(spec.min), high.min(spec.max));
    (high > low).then_some(Candidate { id, key, low, high, scale, refit_from: None, tied: None, lifts, split_at })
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

/// Effects already on whose main parameter a round also refits: the
/// levels a rig's log can correct (friction, dead zone, delay, lags,
/// pivot damping, the angle's zero). Saturation, motor inertia and the
/// sensor resolutions are left as the profile has them.
pub const REFITTABLE: &[EffectId] = &[
    EffectId::Viscous,
    EffectId::Coulomb,
    EffectId::Stiction,
    EffectId::DeadZone,
    EffectId::Delay,
    EffectId::AmpLag,
    EffectId::PivotDamping,
    EffectId::AngleOffset,
    EffectId::BackEmf,
];

/// The refit of an effect that is on: its main parameter over a range
/// around the current value (a third to three times, or the missing-effect
/// range where that is wider), or `None` if it is off or not refittable.
pub fn refit_candidate(id: EffectId, profile: &Profile, max_abs_command: f64) -> Option<Candidate> {
    use EffectId::*;
    if !profile.is_on(id) || !REFITTABLE.contains(&id) {
        return None;
    }
    let key = main_key(id, profile.actuation);
    let now = profile.value(id, key);
    let mut off = profile.clone();
    off.set_on(id, false);
    let base = candidate(id, &off, max_abs_command)?;
    let (mut low, mut high) = (base.low, base.high);
    let mut tied = None;
    match id {
        Coulomb if profile.is_on(Stiction) && now > 0.0 => {
            // Sliding and breakaway move together (one friction level).
            let ratio = profile.values::<kinds::Stiction>().breakaway_n / now;
            tied = Some((Stiction, "breakaway_n", ratio));
            (low, high) = (now / 3.0, (3.0 * now).min(30.0 / ratio));
        }
        Stiction => {
            let coulomb = profile.params::<kinds::Coulomb>().coulomb_n;
            (low, high) = (coulomb, (3.0 * now).max(coulomb + 1.0));
        }
        AngleOffset => (low, high) = (now - 0.2, now + 0.2),
        Delay | AmpLag => {}
        _ if now > 0.0 => (low, high) = (low.min(now / 3.0), high.max(3.0 * now)),
        _ => {}
    }
    let spec = profile.spec_of(&format!("effects.{}.{key}", id.name())).ok()?;
    let (low, high) = (low.max(spec.min), high.min(spec.max));
    (high > low).then_some(Candidate { id, key, low, high, scale: base.scale, refit_from: Some(now), tied, lifts: None, split_at: None })
}

/// Cost rise over which a fitted value is told from its range's end: the
/// 95 % point of chi-squared with one degree of freedom (the cost is
/// minus twice the log-likelihood), so an end within this of the minimum
/// lies inside the value's 95 % profile-likelihood interval.
pub const BOUND_COST: f64 = 3.84;

/// Whether the fit `m` of `c` sits on its search bound: within 1 % of the
/// range ([`Candidate::at_bound`]), or in the grid's outer cell with the
/// end's cost within [`BOUND_COST`] of the minimum. Why: a value the data
/// cannot tell from the end is on the bound in every sense that matters
/// (the truth may lie beyond), wherever the optimizer stopped. An amplifier
/// lag fitted at 0.154 ms on its 0.1-100 ms log range is flagged so; a
/// pivot's dry friction at 0.0198 of 0.02 N m is not, its end costing more.
pub fn bound_of(c: &Candidate, m: Minimum, cost: &dyn Fn(f64) -> f64) -> Option<&'static str> {
    c.at_bound(m.value).or_else(|| {
        let (side, end) = c.near_end(m.value)?;
        (cost(end) - m.cost < BOUND_COST).then_some(side)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(low: f64, high: f64, scale: Scale) -> Candidate {
        Candidate { id: EffectId::AmpLag, key: "amp_time_constant_s", low, high, scale, refit_from: None, tied: None, lifts: None, split_at: None }
    }

    #[test]
    fn a_bound_is_measured_on_the_search_scale_and_widened_where_the_end_fits_as_well() {
        let log = cand(1e-4, 0.1, Scale::Log);
        // 0.2 ms is 10 % of the log range from its low end (linearly, 0.1 %).
        assert_eq!(log.at_bound(2e-4), None);
        assert_eq!(log.at_bound(1.05e-4), Some("low"));
        assert_eq!(log.near_end(1.5e-4), Some(("low", 1e-4)));
        assert_eq!(log.near_end(2e-4), None);
        let lin = cand(0.0, 0.02, Scale::Linear);
        assert_eq!(lin.at_bound(0.0197), None);
        assert_eq!(lin.at_bound(0.0199), Some("high"));
        assert_eq!(lin.near_end(0.0197), Some(("high", 0.02)));
        // A natural zero is no bound.
        assert_eq!(lin.near_end(0.0001), None);
        assert_eq!(cand(0.0, 5.0, Scale::Integer).near_end(4.0), None);
        // In the outer cell, flagged when the end's cost is within BOUND_COST of the minimum.
        let m = Minimum { value: 0.0197, cost: 100.0, evaluations: 0 };
        assert_eq!(bound_of(&lin, m, &|_| 100.0 + 0.5 * BOUND_COST), Some("high"));
        assert_eq!(bound_of(&lin, m, &|_| 100.0 + 2.0 * BOUND_COST), None);
        // Away from the ends the cost is not consulted.
        let mid = Minimum { value: 0.01, cost: 100.0, evaluations: 0 };
        assert_eq!(bound_of(&lin, mid, &|_| panic!("evaluated")), None);
    }
}
