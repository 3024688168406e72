//! A look-alike pair's designed experiment (`cartpend sysid design --for
//! A,B`), run on the independent reference engine (tests/common/refsim.rs):
//! the diagnosis of its log names the right one of the pair, at its true
//! value, and no ambiguity is left (issue 12, item 3: "given a log that
//! contains such an experiment, both effects are named right").
//!
//! Only the command sequence comes from sysid (`design` picks the
//! excitation, `synth::excitation` writes it); the rig that answers it is
//! the reference engine.

mod common;

use common::refsim::{run_open_loop, RigParams};
use env_core::{EffectId, Profile};
use sysid::Log;
use sysid::{design, settle, Plan};
use sysid::Options;
use sysid::{diagnose, Diagnosis};

/// Length of each designed run, s (as long as the mixed logs of refit.rs).
const SECONDS: f64 = 30.0;

/// The designed run for the pair on `nominal`, as `cartpend sysid design`
/// writes it: checked on the model's rigs, made gentler if it must be.
fn designed_plan(pair: [EffectId; 2], nominal: &Profile) -> Plan {
    let steps = design(&pair, nominal, SECONDS);
    assert_eq!(steps.len(), 1, "one separating experiment for the pair: {steps:?}");
    let checked = settle(&steps[0], nominal, 1).unwrap_or_else(|e| panic!("the design did not pass its check: {e}"));
    checked.expect("the pair's experiment is one open-loop run").plan
}

/// The reference engine's log of the designed run: its commands sent as
/// they are, nothing fed back.
fn designed_log(truth: &RigParams, pair: [EffectId; 2], nominal: &Profile, seed: u64) -> Log {
    let plan = designed_plan(pair, nominal);
    let log = run_open_loop(truth, &plan.commands, 0.0, [0.0, 0.0, plan.theta0_rad, 0.0], seed);
    assert_eq!(log.u, plan.commands, "the log's command column is the plan's, sample for sample");
    log
}

fn diagnose_designed(
    truth: &RigParams,
    pair: [EffectId; 2],
    nominal: &Profile,
    seed: u64,
) -> Diagnosis {
    let d = diagnose(
        designed_log(truth, pair, nominal, seed),
        nominal,
        None,
        &Options::default(),
    );
    common::print(&d);
    d
}

/// Exactly `id` named, `key` within 20 % of `truth`, not on a bound, no
/// ambiguity reported, the gap at least halved.
fn assert_named(d: &Diagnosis, id: EffectId, key: &str, truth: f64) {
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        vec![id.name()],
        "named {names:?}, ambiguous {:?}",
        d.outcome.ambiguous
    );
    let e = &d.outcome.named[0];
    assert!(e.at_bound.is_none(), "{e:?} at its bound");
    let v = e.params[key];
    eprintln!(
        "RESULT {}: fitted {key} {v:.5}, truth {truth}, gap {:.5} -> {:.5}",
        id.name(),
        d.gap_before.total(),
        d.gap_after.total()
    );
    assert!(
        (v - truth).abs() <= 0.2 * truth.abs() + 1e-9,
        "{key} fitted {v}, truth {truth}"
    );
    assert!(
        d.outcome.ambiguous.is_empty(),
        "ambiguous {:?}",
        d.outcome.ambiguous
    );
    assert!(
        d.gap_after.total() <= 0.5 * d.gap_before.total(),
        "gap {} -> {}",
        d.gap_before.total(),
        d.gap_after.total()
    );
}

/// The delay-or-lag pair's pulses: a command delay one sample longer than the
/// nominal's is a delay refit, not an amplifier lag (issue 12's case, where a
/// mixed log named `amp_lag`).
#[test]
fn a_delay_one_sample_long_is_named_a_delay_on_the_designed_pulses() {
    let mut truth = RigParams::thesis();
    truth.command_delay_samples = 2;
    let d = diagnose_designed(
        &truth,
        [EffectId::Delay, EffectId::AmpLag],
        &Profile::report_rig(),
        31,
    );
    assert_named(&d, EffectId::Delay, "command_delay_samples", 2.0);
    assert!(
        d.outcome.named[0].refit.is_some(),
        "{:?} not marked as a refit",
        d.outcome.named[0]
    );
}

/// The same pulses on a rig whose amplifier lags by 4 ms (off in the
/// nominal): an amplifier lag, not a longer delay.
#[test]
fn a_missing_amplifier_lag_is_named_a_lag_on_the_designed_pulses() {
    let mut truth = RigParams::thesis();
    truth.amp_time_constant_s = 0.004;
    let d = diagnose_designed(
        &truth,
        [EffectId::Delay, EffectId::AmpLag],
        &Profile::report_rig(),
        32,
    );
    assert_named(&d, EffectId::AmpLag, "amp_time_constant_s", 0.004);
}

/// The stiction-or-dead-zone pair's slow ramps from rest and from motion: a
/// 1 A current dead zone (0 in the nominal) is a dead zone refit, not more
/// stiction.
#[test]
fn a_dead_zone_is_named_a_dead_zone_on_the_designed_ramps() {
    let mut truth = RigParams::thesis();
    truth.dead_zone_a = 1.0;
    let d = diagnose_designed(
        &truth,
        [EffectId::Stiction, EffectId::DeadZone],
        &Profile::report_rig(),
        33,
    );
    assert_named(&d, EffectId::DeadZone, "dead_zone_current_a", 1.0);
}

/// The same ramps on a rig whose breakaway is 30 % above the nominal's
/// (sliding friction as nominal): a stiction refit, not a dead zone.
#[test]
fn a_higher_breakaway_is_named_stiction_on_the_designed_ramps() {
    let mut truth = RigParams::thesis();
    truth.breakaway_n *= 1.3;
    let d = diagnose_designed(
        &truth,
        [EffectId::Stiction, EffectId::DeadZone],
        &Profile::report_rig(),
        34,
    );
    assert_named(&d, EffectId::Stiction, "breakaway_n", truth.breakaway_n);
}

/// The pivot pair's free swing from 0.3 rad off hanging (no command): a
/// viscous pivot (off in the nominal) is named viscous, not dry, since the
/// swing shrinks by a fixed ratio per period.
#[test]
fn a_viscous_pivot_is_named_pivot_damping_on_the_designed_free_swing() {
    let mut truth = RigParams::thesis();
    truth.pivot_damping_n_m_s_per_rad = 0.003;
    let d = diagnose_designed(
        &truth,
        [EffectId::PivotDamping, EffectId::PivotCoulomb],
        &Profile::report_rig(),
        35,
    );
    assert_named(
        &d,
        EffectId::PivotDamping,
        "pivot_damping_n_m_s_per_rad",
        0.003,
    );
}

/// The same free swing on a rig whose pivot has a dry torque of 2 mN m (off
/// in the nominal; the engine's is a hard sign, env-core's a tanh): named
/// dry, not viscous, since the swing shrinks by a fixed angle per period.
#[test]
fn a_dry_pivot_is_named_pivot_coulomb_on_the_designed_free_swing() {
    let mut truth = RigParams::thesis();
    truth.pivot_coulomb_n_m = 0.002;
    let d = diagnose_designed(&truth, [EffectId::PivotDamping, EffectId::PivotCoulomb], &Profile::report_rig(), 36);
    assert_named(&d, EffectId::PivotCoulomb, "pivot_coulomb_n_m", 0.002);
}

/// The report rig's nominal with Coulomb friction off (the breakaway kept).
fn without_coulomb() -> Profile {
    let mut p = Profile::report_rig();
    p.set_on(EffectId::Coulomb, false);
    p
}

/// Issue 36, item 3: designed on a model that lacks Coulomb friction, the
/// pulses of the Coulomb / dead-zone pair used to be too weak to break the
/// cart free (2 A and 3 A against 2.5 A) and carried the simulated cart's
/// centering, and the reference engine's log named Coulomb at 6.78 N
/// (+28 %). Designed now, the rig with Coulomb friction is named Coulomb at
/// its value, with no dead zone and no ambiguity.
#[test]
fn a_missing_coulomb_is_named_coulomb_on_the_designed_pulses() {
    let truth = RigParams::thesis();
    let d = diagnose_designed(&truth, [EffectId::Coulomb, EffectId::DeadZone], &without_coulomb(), 37);
    assert_named(&d, EffectId::Coulomb, "coulomb_n", truth.coulomb_n);
}

/// The same pair's pulses on a rig with a 1 A current dead zone (0 in the
/// nominal): a dead zone, not more friction.
#[test]
fn a_dead_zone_is_named_a_dead_zone_on_the_designed_pulses() {
    let mut truth = RigParams::thesis();
    truth.dead_zone_a = 1.0;
    let d = diagnose_designed(&truth, [EffectId::Coulomb, EffectId::DeadZone], &Profile::report_rig(), 38);
    assert_named(&d, EffectId::DeadZone, "dead_zone_current_a", 1.0);
}

/// The designed pulses are fixed before the run (the same on any rig and
/// noise seed), mostly exact zero (rest and coast-downs), start above the
/// real cart's breakaway with room, stay inside the amplifier, and keep
/// the reference engine's cart inside the envelope the design states.
#[test]
fn the_designed_pulses_are_pure_feedforward_and_stay_in_their_envelope() {
    let nominal = without_coulomb();
    let step = &design(&[EffectId::Coulomb, EffectId::DeadZone], &nominal, SECONDS)[0];
    let checked = settle(step, &nominal, 1).unwrap().unwrap();
    assert_eq!(checked.plan, settle(step, &nominal, 1).unwrap().unwrap().plan);
    let u = &checked.plan.commands;
    let zeros = u.iter().filter(|v| **v == 0.0).count() as f64 / u.len() as f64;
    assert!(zeros > 0.6, "exact zero command in {zeros} of the run");
    let truth = RigParams::thesis();
    let breakaway_a = truth.breakaway_n * truth.pulley_radius_m / truth.torque_constant_n_m_per_a;
    let smallest = u.iter().filter(|v| **v != 0.0).fold(f64::INFINITY, |m, v| m.min(v.abs()));
    assert!(smallest >= 1.3 * breakaway_a, "smallest pulse {smallest} A against a {breakaway_a} A breakaway");
    let e = &checked.envelope;
    assert!(e.max_abs_command <= 0.8 * truth.max_current_a + 1e-9 && e.stop_beyond_m < truth.soft_limit_m);
    for seed in [1, 2, 3] {
        let log = run_open_loop(&truth, u, 0.0, [0.0, 0.0, checked.plan.theta0_rad, 0.0], seed);
        let reach = log.x_m.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(reach <= e.stop_beyond_m, "seed {seed}: the cart reached {reach} m, stop at {} m", e.stop_beyond_m);
        assert!(reach > 0.02, "seed {seed}: the cart barely moved ({reach} m)");
    }
    // both members were simulated and came out as themselves
    let names: Vec<&str> = checked.members.iter().map(|m| m.effect.as_str()).collect();
    assert_eq!(names, ["coulomb", "dead_zone"]);
    assert!(checked.members.iter().all(|m| m.separated && m.named == [m.effect.clone()]), "{:?}", checked.members);
}

/// An amplifier too weak to break the cart free (2 A against 2.5 A): the
/// pulses cannot separate the pair, and the design says so instead of
/// writing a run that shows nothing.
#[test]
fn a_design_the_amplifier_cannot_drive_is_refused() {
    let mut nominal = Profile::report_rig();
    nominal.set("effects.saturation.max_current_a", 2.0).unwrap();
    let step = &design(&[EffectId::Coulomb, EffectId::DeadZone], &nominal, SECONDS)[0];
    let err = settle(step, &nominal, 1).unwrap_err();
    assert!(err.contains("does not separate them on the model") && err.contains("not written"), "{err}");
}

/// Both members on the rig, Coulomb missing from the model and the dead
/// zone at its 0: the designed pulses name both, each at its value (a
/// Coulomb level that absorbed the dead zone would come out high, as the
/// earlier design's 6.78 N did).
#[test]
fn coulomb_and_a_dead_zone_together_are_both_named_on_the_designed_pulses() {
    let mut truth = RigParams::thesis();
    truth.dead_zone_a = 1.0;
    let d = diagnose_designed(&truth, [EffectId::Coulomb, EffectId::DeadZone], &without_coulomb(), 39);
    let mut names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    names.sort();
    assert_eq!(names, ["coulomb", "dead_zone"], "ambiguous {:?}", d.outcome.ambiguous);
    let value = |n: &str, k: &str| d.outcome.named.iter().find(|e| e.name == n).unwrap().params[k];
    let (fc, dz) = (value("coulomb", "coulomb_n"), value("dead_zone", "dead_zone_current_a"));
    eprintln!("RESULT coulomb + dead zone: coulomb {fc:.4} N (5.29), dead zone {dz:.4} A (1)");
    assert!((fc - truth.coulomb_n).abs() <= 0.1 * truth.coulomb_n && (dz - 1.0).abs() <= 0.15, "coulomb {fc} N, dead zone {dz} A");
}
