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
use env_core::{Actuation, EffectId, Profile};
use sysid::Log;
use sysid::design;
use sysid::Options;
use sysid::{centering_gain_per_m, excitation};
use sysid::{diagnose, Diagnosis};

/// Length of each designed run, s (as long as the mixed logs of refit.rs).
const SECONDS: f64 = 30.0;

/// The reference engine's log of the experiment `design` gives for the pair.
fn designed_log(truth: &RigParams, pair: [EffectId; 2], seed: u64) -> Log {
    let steps = design(&pair, Actuation::Current, SECONDS);
    assert_eq!(
        steps.len(),
        1,
        "one separating experiment for the pair: {steps:?}"
    );
    let spec = steps[0]
        .synth
        .as_ref()
        .expect("the pair's experiment is one open-loop run");
    let pattern = excitation(
        spec.excitation,
        spec.amplitude,
        spec.seconds,
        truth.period_s,
    );
    run_open_loop(
        truth,
        &pattern,
        centering_gain_per_m(Actuation::Current),
        [0.0, 0.0, spec.theta0_rad, 0.0],
        seed,
    )
}

fn diagnose_designed(
    truth: &RigParams,
    pair: [EffectId; 2],
    nominal: &Profile,
    seed: u64,
) -> Diagnosis {
    let d = diagnose(
        designed_log(truth, pair, seed),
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

/// The delay-or-lag pair's PRBS: a command delay one sample longer than the
/// nominal's is a delay refit, not an amplifier lag (issue 12's case, where a
/// mixed log named `amp_lag`).
#[test]
fn a_delay_one_sample_long_is_named_a_delay_on_the_designed_prbs() {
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

/// The same PRBS on a rig whose amplifier lags by 4 ms (off in the
/// nominal): an amplifier lag, not a longer delay.
#[test]
fn a_missing_amplifier_lag_is_named_a_lag_on_the_designed_prbs() {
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
