//! Experiments to run on the rig: the ones that separate a look-alike pair
//! ([`crate::lookalike::LOOK_ALIKES`]) or identify one effect
//! ([`crate::sensitivity::identifying_experiment`]), as text and, where one
//! open-loop command sequence does it, as a [`Plan`]: a feedforward
//! schedule sized from the model's breakaway ([`crate::schedule`]), which
//! `design_check::settle` checks on the model's rigs before
//! `cartpend sysid design --for coulomb,dead_zone --out DIR` writes it.
//!
//! Why a design step and not a longer log: a balancing log or a mixed
//! excitation may leave a pair unseparated (Coulomb friction absorbs a dead
//! zone). The step names the experiment whose log tells them apart, so the
//! next diagnosis can.

use std::f64::consts::PI;

use env_core::{EffectId, Profile};

use crate::lookalike::LOOK_ALIKES;
use crate::schedule::{schedule, silence, Gentleness, GENTLENESS};
use crate::sensitivity::identifying_experiment;
use crate::synth::Excitation;

/// The starting angle of a free swing: 0.3 rad from hanging (the swing's
/// decay is then the pivot's friction alone).
pub const FREE_SWING_FROM_HANGING_RAD: f64 = 0.3;

/// One experiment of a design.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignStep {
    /// The effects it identifies or separates.
    pub ids: Vec<EffectId>,
    /// Their catalog names.
    pub effects: Vec<&'static str>,
    /// What to run and why it tells them apart.
    pub experiment: &'static str,
    /// The open-loop run that does it, if one command sequence can (else the
    /// text says what to run, e.g. two drives).
    pub plan: Option<Plan>,
}

/// A designed open-loop run: what to send the rig, fixed before it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub excitation: Excitation,
    /// No command at all: the pendulum swings or hangs, the cart is at rest.
    pub silent: bool,
    /// The command at each control period (A, or V on the voltage drive):
    /// pure feedforward, no term depends on the cart's response.
    pub commands: Vec<f64>,
    /// The pendulum's starting angle, rad (pi: hanging at rest).
    pub theta0_rad: f64,
    /// How firm the schedule is (`design_check` makes it gentler when a
    /// simulated run leaves the safety envelope).
    pub gentleness: Gentleness,
}

impl Plan {
    /// The same run at another gentleness, on `nominal`, `seconds` long.
    pub fn with_gentleness(&self, nominal: &Profile, g: Gentleness) -> Plan {
        let seconds = self.commands.len() as f64 * nominal.rig_constants().control_period_s;
        let commands = if self.silent { silence(nominal, seconds) } else { schedule(self.excitation, nominal, seconds, g) };
        Plan { commands, gentleness: g, ..self.clone() }
    }
}

/// The open-loop command sequence of a pair's separating experiment.
fn pair_excitation(a: EffectId, b: EffectId) -> Option<Excitation> {
    use EffectId::*;
    match (a, b) {
        // pulses followed by zero command while the cart slides: coast-downs
        (Coulomb, DeadZone) => Some(Excitation::Steps),
        (Stiction, DeadZone) => Some(Excitation::Ramps),
        // pulses from rest: each edge shows a delay as a shift and a lag as a
        // softened rise, and each coast to rest ends the replay's drift (a pure
        // feedforward PRBS keeps the cart moving, and a free run of it drifts
        // from the log: a delay 1 -> 2 samples was named nothing, or a lag)
        (Delay, AmpLag) => Some(Excitation::Steps),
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
        PivotDamping | PivotCoulomb | AngleOffset => Some(Excitation::Steps), // silent
        Delay | AmpLag | MotorInertia => Some(Excitation::Steps),
        BackEmf => Some(Excitation::Ramps),
        // beyond the amplifier's limit: the amplitude is the user's to choose
        Saturation => None,
        _ => Some(Excitation::Mix),
    }
}

/// The run for `excitation` on `nominal`: the pivot and angle experiments
/// send no command (a free swing from 0.3 rad, or hanging at rest).
fn plan(excitation: Excitation, effects: &[EffectId], nominal: &Profile, seconds: f64) -> Plan {
    use EffectId::*;
    let swing = effects.iter().all(|e| matches!(e, PivotDamping | PivotCoulomb));
    let silent = swing || effects == [AngleOffset];
    let g = GENTLENESS[0];
    let commands = if silent { silence(nominal, seconds) } else { schedule(excitation, nominal, seconds, g) };
    let theta0_rad = if swing { PI - FREE_SWING_FROM_HANGING_RAD } else { PI };
    Plan { excitation, silent, commands, theta0_rad, gentleness: g }
}

/// The experiments for `effects` on the nominal model: one per look-alike
/// pair among them (the separating experiment), then one per effect not in
/// such a pair (its identifying experiment). Each open-loop run lasts
/// `seconds`, its pulses sized from the nominal's breakaway
/// ([`crate::schedule`]). `design_check::settle` checks a plan before it
/// is written.
pub fn design(effects: &[EffectId], nominal: &Profile, seconds: f64) -> Vec<DesignStep> {
    let mut steps = Vec::new();
    let mut covered: Vec<EffectId> = Vec::new();
    for &(a, b, text) in LOOK_ALIKES {
        if effects.contains(&a) && effects.contains(&b) {
            let plan = pair_excitation(a, b).map(|x| plan(x, &[a, b], nominal, seconds));
            steps.push(DesignStep { ids: vec![a, b], effects: vec![a.name(), b.name()], experiment: text, plan });
            covered.extend([a, b]);
        }
    }
    for &id in effects {
        if !covered.contains(&id) {
            let plan = single_excitation(id).map(|x| plan(x, &[id], nominal, seconds));
            steps.push(DesignStep { ids: vec![id], effects: vec![id.name()], experiment: identifying_experiment(id), plan });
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
            let steps = design(&[b, a], &Profile::report_rig(), 20.0);
            assert_eq!(steps.len(), 1, "{a:?} {b:?}");
            assert_eq!(steps[0].effects, vec![a.name(), b.name()]);
            assert_eq!(steps[0].experiment, text);
        }
    }

    #[test]
    fn every_catalog_effect_gets_a_step_and_repeats_are_dropped() {
        for &id in EffectId::ALL {
            let steps = design(&[id, id], &voltage(), 20.0);
            assert_eq!(steps.len(), 1, "{id:?}");
            assert_eq!(steps[0].effects, vec![id.name()]);
            assert!(!steps[0].experiment.is_empty());
        }
    }

    #[test]
    fn the_pivot_pair_swings_freely_and_coulomb_dead_zone_pulses() {
        let rig = Profile::report_rig();
        let pivot = design(&[EffectId::PivotDamping, EffectId::PivotCoulomb], &rig, 20.0);
        let s = pivot[0].plan.as_ref().unwrap();
        assert!(s.silent && s.commands.iter().all(|u| *u == 0.0) && s.commands.len() == 4000);
        assert!((s.theta0_rad - (PI - FREE_SWING_FROM_HANGING_RAD)).abs() < 1e-12);
        let cd = design(&[EffectId::Coulomb, EffectId::DeadZone, EffectId::Delay], &rig, 20.0);
        assert_eq!(cd.len(), 2);
        let pulses = cd[0].plan.as_ref().unwrap();
        assert_eq!(pulses.excitation, Excitation::Steps);
        assert!(!pulses.silent && pulses.commands.iter().any(|u| *u > 3.0));
        assert_eq!(cd[1].effects, vec!["delay"]);
        assert!(design(&[EffectId::Viscous, EffectId::BackEmf], &voltage(), 20.0)[0].plan.is_none());
    }

    #[test]
    fn a_plan_made_gentler_keeps_its_kind_length_and_start() {
        let rig = Profile::report_rig();
        let p = design(&[EffectId::Coulomb, EffectId::DeadZone], &rig, 20.0)[0].plan.clone().unwrap();
        let g = p.with_gentleness(&rig, GENTLENESS[3]);
        assert_eq!((g.excitation, g.silent, g.theta0_rad, g.commands.len()), (p.excitation, p.silent, p.theta0_rad, 4000));
        assert!(g.commands.iter().map(|u| u.abs()).fold(0.0, f64::max) < p.commands.iter().map(|u| u.abs()).fold(0.0, f64::max));
    }

    fn voltage() -> Profile {
        let mut p = Profile::report_rig();
        p.actuation = env_core::Actuation::Voltage;
        p
    }
}
