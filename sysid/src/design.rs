//! Experiments to run on the rig: the ones that separate a look-alike pair
//! ([`crate::lookalike::LOOK_ALIKES`]) or identify one effect
//! ([`crate::sensitivity::identifying_experiment`]), as text and, where one
//! open-loop command sequence does it, as a [`SynthSpec`] whose log shows
//! the experiment (`cartpend sysid design --for coulomb,dead_zone --out DIR`).
//!
//! Why a design step and not a longer log: a balancing log or a mixed
//! excitation may leave a pair unseparated (Coulomb friction absorbs a dead
//! zone). The step names the experiment whose log tells them apart, so the
//! next diagnosis can.

use std::f64::consts::PI;

use env_core::{Actuation, EffectId};

use crate::lookalike::LOOK_ALIKES;
use crate::sensitivity::identifying_experiment;
use crate::synth::{Excitation, SynthSpec};

/// The starting angle of a free swing: 0.3 rad from hanging (the swing's
/// decay is then the pivot's friction alone).
pub const FREE_SWING_FROM_HANGING_RAD: f64 = 0.3;

/// One experiment of a design.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignStep {
    /// The effects it identifies or separates (catalog names).
    pub effects: Vec<&'static str>,
    /// What to run and why it tells them apart.
    pub experiment: &'static str,
    /// The open-loop run that does it, if one command sequence can (else the
    /// text says what to run, e.g. two drives).
    pub synth: Option<SynthSpec>,
}

/// The open-loop command sequence of a pair's separating experiment.
fn pair_excitation(a: EffectId, b: EffectId) -> Option<Excitation> {
    use EffectId::*;
    match (a, b) {
        // pulses followed by zero command while the cart slides: coast-downs
        (Coulomb, DeadZone) => Some(Excitation::Steps),
        (Stiction, DeadZone) => Some(Excitation::Ramps),
        // 50 ms bits reach 10 Hz, where a lag attenuates and a delay only shifts
        (Delay, AmpLag) => Some(Excitation::Prbs),
        // the pivot pair: a free swing (no command)
        (PivotDamping, PivotCoulomb) => Some(Excitation::Steps),
        // needs two drives or two supply levels: not one command sequence
        _ => None,
    }
}

/// The open-loop command sequence of one effect's identifying experiment.
fn single_excitation(id: EffectId) -> Option<Excitation> {
    use EffectId::*;
    match id {
        PivotDamping | PivotCoulomb | AngleOffset => Some(Excitation::Steps), // with zero amplitude
        Delay | AmpLag => Some(Excitation::Prbs),
        MotorInertia => Some(Excitation::Steps),
        BackEmf => Some(Excitation::Ramps),
        // beyond the amplifier's limit: the amplitude is the user's to choose
        Saturation => None,
        _ => Some(Excitation::Mix),
    }
}

/// The run for `excitation` on a rig of `actuation`: the pivot and angle
/// experiments send no command (free swing from 0.3 rad, or hanging at rest).
fn synth_spec(excitation: Excitation, effects: &[EffectId], actuation: Actuation, seconds: f64) -> SynthSpec {
    use EffectId::*;
    let mut spec = SynthSpec::open_loop(excitation, seconds, actuation);
    if effects.iter().all(|e| matches!(e, PivotDamping | PivotCoulomb)) {
        spec.amplitude = 0.0;
        spec.theta0_rad = PI - FREE_SWING_FROM_HANGING_RAD;
    } else if effects == [AngleOffset] {
        spec.amplitude = 0.0;
    }
    spec
}

/// The experiments for `effects`: one per look-alike pair among them (the
/// separating experiment), then one per effect not in such a pair (its
/// identifying experiment). Each open-loop run lasts `seconds`.
pub fn design(effects: &[EffectId], actuation: Actuation, seconds: f64) -> Vec<DesignStep> {
    let mut steps = Vec::new();
    let mut covered: Vec<EffectId> = Vec::new();
    for &(a, b, text) in LOOK_ALIKES {
        if effects.contains(&a) && effects.contains(&b) {
            let synth = pair_excitation(a, b).map(|x| synth_spec(x, &[a, b], actuation, seconds));
            steps.push(DesignStep { effects: vec![a.name(), b.name()], experiment: text, synth });
            covered.extend([a, b]);
        }
    }
    for &id in effects {
        if !covered.contains(&id) {
            let synth = single_excitation(id).map(|x| synth_spec(x, &[id], actuation, seconds));
            steps.push(DesignStep { effects: vec![id.name()], experiment: identifying_experiment(id), synth });
            covered.push(id);
        }
    }
    steps
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_look_alike_pair_gets_its_separating_experiment_as_one_step() {
        for &(a, b, text) in LOOK_ALIKES {
            let steps = design(&[b, a], Actuation::Current, 20.0);
            assert_eq!(steps.len(), 1, "{a:?} {b:?}");
            assert_eq!(steps[0].effects, vec![a.name(), b.name()]);
            assert_eq!(steps[0].experiment, text);
        }
    }

    #[test]
    fn every_catalog_effect_gets_a_step_and_repeats_are_dropped() {
        for &id in EffectId::ALL {
            let steps = design(&[id, id], Actuation::Voltage, 20.0);
            assert_eq!(steps.len(), 1, "{id:?}");
            assert_eq!(steps[0].effects, vec![id.name()]);
            assert!(!steps[0].experiment.is_empty());
        }
    }

    #[test]
    fn the_pivot_pair_swings_freely_and_coulomb_dead_zone_pulses() {
        let pivot = design(&[EffectId::PivotDamping, EffectId::PivotCoulomb], Actuation::Current, 20.0);
        let s = pivot[0].synth.as_ref().unwrap();
        assert_eq!(s.amplitude, 0.0);
        assert!((s.theta0_rad - (PI - FREE_SWING_FROM_HANGING_RAD)).abs() < 1e-12);
        let cd = design(&[EffectId::Coulomb, EffectId::DeadZone, EffectId::Delay], Actuation::Current, 20.0);
        assert_eq!(cd.len(), 2);
        assert_eq!(cd[0].synth.as_ref().unwrap().excitation, Excitation::Steps);
        assert_eq!(cd[1].effects, vec!["delay"]);
        assert!(design(&[EffectId::Viscous, EffectId::BackEmf], Actuation::Voltage, 20.0)[0].synth.is_none());
    }
}
