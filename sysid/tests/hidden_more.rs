//! Clean data, two hidden effects, and a closed-loop balancing log.

mod common;

use common::*;
use env_core::{Actuation, EffectId};
use sysid::ReplayMode;
use sysid::SynthSpec;

#[test]
fn clean_data_names_nothing() {
    let nom = nominal(Actuation::Current, &[]);
    let d = run(&nom, &[], &open_loop(Actuation::Current));
    assert!(d.outcome.named.is_empty(), "named {:?}", d.outcome.named);
    assert_eq!(d.gap_before, d.gap_after);
}

#[test]
fn two_hidden_effects_are_both_named() {
    let nom = nominal(Actuation::Current, &[EffectId::Coulomb, EffectId::Delay]);
    let d = run(&nom, &["coulomb=coulomb_n=5.29", "delay=command_delay_samples=2"], &open_loop(Actuation::Current));
    let mut names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    names.sort();
    assert_eq!(names, vec!["coulomb", "delay"]);
    assert!((fitted(&d, EffectId::Coulomb) - 5.29).abs() < 0.15 * 5.29);
    assert_eq!(fitted(&d, EffectId::Delay), 2.0);
    assert!(d.gap_after.total() <= 0.5 * d.gap_before.total());
}

#[test]
fn balancing_log_with_hidden_dead_zone() {
    // The report's best controller balances the rig through an extra 0.5 A
    // amplifier dead zone; the replay predicts 0.2 s ahead from fitted segment starts.
    let nom = nominal(Actuation::Current, &[EffectId::DeadZone]);
    let d = run(&nom, &["dead_zone=dead_zone_current_a=0.5"], &SynthSpec::balance(30.0));
    assert!(matches!(d.experiment.mode, ReplayMode::Shooting { .. }));
    let log = &d.experiment.log;
    assert!(log.theta_rad.iter().all(|t| t.abs() < 0.3), "the truth run fell");
    for (_, g) in &d.gap_before.channels {
        assert!(g.rms.is_finite() && g.rms < 0.1, "replay diverged: {g:?}");
    }
    assert_single(&d, EffectId::DeadZone, 0.5);
}
