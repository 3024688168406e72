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
/// turn noise into a correction (0 false positives), nor into an effect
/// seen and not named.
#[test]
fn clean_engine_logs_name_nothing() {
    let p = RigParams::thesis();
    for seed in 101..121 {
        let d = diagnose(mix_log(&p, 20.0, seed), &Profile::report_rig(), None, &Options::default());
        assert!(d.outcome.named.is_empty(), "seed {seed}: named {:?}", d.outcome.named);
        assert!(d.outcome.ambiguous.is_empty(), "seed {seed}: {:?}", d.outcome.ambiguous);
        assert!(d.outcome.seen_not_named.is_empty(), "seed {seed}: seen {:?}", d.outcome.seen_not_named);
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

/// Issue 36, item 4: a Stribeck peak (0.01 m/s, off in the nominal) on a
/// rig whose breakaway is also 30 % above the nominal's (7.43 N for 5.715;
/// the report's case had the stiction refit absorb the peak, 7.78 N, and
/// no Stribeck named). Seeds 1-3 of the mixed log: both are named, the
/// breakaway refitted within 2 % and the Stribeck speed within 15 %,
/// nothing ambiguous.
#[test]
fn a_stribeck_peak_and_a_higher_breakaway_are_both_named() {
    let truth = RigParams { stribeck_velocity_m_s: 0.01, breakaway_n: 1.3 * 5.715, ..RigParams::thesis() };
    for seed in 1..=3 {
        let d = diagnose_engine(&truth, &Profile::report_rig(), seed);
        let mut names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        names.sort();
        assert_eq!(names, ["stiction", "stribeck"], "seed {seed}: ambiguous {:?}", d.outcome.ambiguous);
        let value = |n: &str, k: &str| d.outcome.named.iter().find(|e| e.name == n).unwrap().params[k];
        let (fs, vs) = (value("stiction", "breakaway_n"), value("stribeck", "stribeck_velocity_m_s"));
        eprintln!("RESULT stribeck + breakaway, seed {seed}: breakaway {fs:.4} N ({:.4}), stribeck {vs:.5} m/s (0.01)", truth.breakaway_n);
        assert!((fs - truth.breakaway_n).abs() <= 0.02 * truth.breakaway_n, "seed {seed}: breakaway {fs}");
        assert!((vs - 0.01).abs() <= 0.15 * 0.01, "seed {seed}: stribeck {vs}");
        assert!(d.outcome.ambiguous.is_empty(), "seed {seed}: {:?}", d.outcome.ambiguous);
    }
}
