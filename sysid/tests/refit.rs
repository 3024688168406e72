//! Wrong values of effects that are on are corrected, named as refits, on
//! logs of the independent reference engine (tests/common/refsim.rs):
//! rail friction +-50 %, command delay +-1 sample, dead zone +-50 %. Clean
//! engine logs name nothing.

mod common;

use common::refsim::{mix_log, RigParams};
use env_core::{EffectId, Profile};
use sysid::Options;
use common::assert_refit;
use sysid::{diagnose, Diagnosis};

fn diagnose_engine(p: &RigParams, nominal: &Profile, seed: u64) -> Diagnosis {
    let d = diagnose(mix_log(p, 30.0, seed), nominal, None, &Options::default());
    common::print(&d);
    d
}

fn friction_scaled(k: f64) -> RigParams {
    let mut p = RigParams::thesis();
    p.coulomb_n *= k;
    p.breakaway_n *= k;
    p
}

#[test]
fn rail_friction_50_percent_high_is_refitted() {
    let p = friction_scaled(1.5);
    let d = diagnose_engine(&p, &Profile::report_rig(), 1);
    assert_refit(&d, EffectId::Coulomb, "coulomb_n", p.coulomb_n);
}

#[test]
fn rail_friction_50_percent_low_is_refitted() {
    let p = friction_scaled(0.5);
    let d = diagnose_engine(&p, &Profile::report_rig(), 2);
    assert_refit(&d, EffectId::Coulomb, "coulomb_n", p.coulomb_n);
}

#[test]
fn delay_one_sample_long_is_refitted() {
    let mut p = RigParams::thesis();
    p.command_delay_samples = 2;
    let d = diagnose_engine(&p, &Profile::report_rig(), 3);
    assert_refit(&d, EffectId::Delay, "command_delay_samples", 2.0);
}

#[test]
fn delay_one_sample_short_is_refitted() {
    let mut p = RigParams::thesis();
    p.command_delay_samples = 0;
    let d = diagnose_engine(&p, &Profile::report_rig(), 4);
    assert_refit(&d, EffectId::Delay, "command_delay_samples", 0.0);
}

/// report-rig with a 1 A current dead zone: the nominal of the dead-zone refits.
fn dead_zone_nominal() -> Profile {
    let mut n = Profile::report_rig();
    n.set("effects.dead_zone.dead_zone_current_a", 1.0).unwrap();
    n
}

#[test]
fn dead_zone_50_percent_high_is_refitted() {
    let mut p = RigParams::thesis();
    p.dead_zone_a = 1.5;
    let d = diagnose_engine(&p, &dead_zone_nominal(), 5);
    assert_refit(&d, EffectId::DeadZone, "dead_zone_current_a", 1.5);
}

#[test]
fn dead_zone_50_percent_low_is_refitted() {
    let mut p = RigParams::thesis();
    p.dead_zone_a = 0.5;
    let d = diagnose_engine(&p, &dead_zone_nominal(), 6);
    assert_refit(&d, EffectId::DeadZone, "dead_zone_current_a", 0.5);
}

/// 20 noise seeds, 20 s each: refits of nine effects that are on must not
/// turn noise into a correction (0 false positives).
#[test]
fn clean_engine_logs_name_nothing() {
    let p = RigParams::thesis();
    for seed in 101..121 {
        let d = diagnose(mix_log(&p, 20.0, seed), &Profile::report_rig(), None, &Options::default());
        assert!(d.outcome.named.is_empty(), "seed {seed}: named {:?}", d.outcome.named);
        assert!(d.outcome.ambiguous.is_empty(), "seed {seed}: {:?}", d.outcome.ambiguous);
    }
}

/// The second source: env-core's own synth, rail friction 50 % high.
#[test]
fn synth_rail_friction_50_percent_high_is_refitted() {
    let nominal = Profile::report_rig();
    let truth_hidden = ["stiction=breakaway_n=8.5725", "coulomb=coulomb_n=7.935"];
    let d = common::run(&nominal, &truth_hidden, &common::open_loop(env_core::Actuation::Current));
    assert_refit(&d, EffectId::Coulomb, "coulomb_n", 7.935);
}
