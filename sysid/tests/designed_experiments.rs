//! A look-alike pair's designed experiment (`cartpend sysid design --for
//! A,B`), run on the independent reference engine (tests/common/refsim.rs):
//! the diagnosis of its log names the right one of the pair, at its true
//! value, and no ambiguity is left (issue 12, item 3: "given a log that
//! contains such an experiment, both effects are named right").
//!
//! Only the command sequence comes from sysid (`design` picks the
//! experiment, `schedule` makes its feedforward commands and checks them on
//! the simulator's drawn rigs); the rig that answers it is the reference
//! engine, sent the commands as they are.

mod common;

use common::refsim::{run_open_loop, RigParams};
use env_core::{EffectId, Profile};
use sysid::{design, schedule, Diagnosis, Log, Options, Schedule};
use sysid::diagnose;

/// Length of each designed run, s (as long as the mixed logs of refit.rs).
const SECONDS: f64 = 30.0;

/// The checked schedule `design` gives for the pair on `nominal` (made
/// once per pair and nominal: each is checked by diagnosing two drawn rigs).
fn designed_schedule(pair: [EffectId; 2], nominal: &Profile) -> Schedule {
    use std::collections::HashMap;
    use std::sync::{Mutex, OnceLock};
    static MADE: OnceLock<Mutex<HashMap<String, Schedule>>> = OnceLock::new();
    let key = format!("{:?} {}", pair, nominal.to_toml_string());
    if let Some(s) = MADE.get_or_init(Default::default).lock().unwrap().get(&key) {
        return s.clone();
    }
    let steps = design(&pair, SECONDS);
    assert_eq!(steps.len(), 1, "one separating experiment for the pair: {steps:?}");
    let plan = steps[0].plan.as_ref().expect("the pair's experiment is one open-loop run");
    let s = schedule(plan, &steps[0].effects, nominal, 1).unwrap_or_else(|e| panic!("{pair:?}: {e}"));
    eprintln!("schedule for {pair:?}: pulses {:.2}, hold {:.3} s, travel {:.3} m; checks {:?}", s.amplitude, s.hold_s, s.predicted_travel_m, s.checks);
    MADE.get().unwrap().lock().unwrap().insert(key, s.clone());
    s
}

/// The reference engine's log of the pair's schedule: only the commands
/// come from sysid, sent as they are (no feedback added).
fn designed_log(truth: &RigParams, pair: [EffectId; 2], nominal: &Profile, seed: u64) -> Log {
    let s = designed_schedule(pair, nominal);
    run_open_loop(truth, &s.u, 0.0, [0.0, 0.0, s.theta0_rad, 0.0], seed)
}

fn diagnose_designed(truth: &RigParams, pair: [EffectId; 2], nominal: &Profile, seed: u64) -> Diagnosis {
    let d = diagnose(designed_log(truth, pair, nominal, seed), nominal, None, &Options::default());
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

/// The Coulomb / dead-zone pair's coast-downs designed on a nominal
/// without Coulomb friction (issue 36, item 3: the old design's 2 A and 3 A
/// pulses did not break that rig free, its command carried the simulated
/// cart's centering, and Coulomb was named alone at 6.78 N, +28 %). On the
/// reference engine with Coulomb 5.29 N and a 1 A dead zone, seeds 1-3:
/// both are named, each within 20 %, nothing ambiguous; with Coulomb alone,
/// Coulomb alone.
#[test]
fn coulomb_and_a_dead_zone_are_both_named_on_coast_downs_designed_without_coulomb() {
    let mut nominal = Profile::report_rig();
    nominal.set_on(EffectId::Coulomb, false);
    let pair = [EffectId::Coulomb, EffectId::DeadZone];
    let s = designed_schedule(pair, &nominal);
    let zero = s.u.iter().filter(|u| **u == 0.0).count() as f64 / s.u.len() as f64;
    assert!(zero > 0.5, "the command is exactly zero in only {:.1} % of the samples", 100.0 * zero);
    for seed in 1..=3 {
        let truth = RigParams { dead_zone_a: 1.0, ..RigParams::thesis() };
        let d = diagnose_designed(&truth, pair, &nominal, seed);
        let mut names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        names.sort();
        assert_eq!(names, ["coulomb", "dead_zone"], "seed {seed}: ambiguous {:?}", d.outcome.ambiguous);
        let value = |n: &str, k: &str| d.outcome.named.iter().find(|e| e.name == n).unwrap().params[k];
        let (fc, dz) = (value("coulomb", "coulomb_n"), value("dead_zone", "dead_zone_current_a"));
        eprintln!("RESULT designed coast-downs, seed {seed}: coulomb {fc:.3} N (5.29), dead zone {dz:.3} A (1.0)");
        assert!((fc - 5.29).abs() <= 0.2 * 5.29 && (dz - 1.0).abs() <= 0.2, "seed {seed}: coulomb {fc}, dead zone {dz}");
        assert!(d.outcome.ambiguous.is_empty(), "seed {seed}: {:?}", d.outcome.ambiguous);
    }
    let d = diagnose_designed(&RigParams::thesis(), pair, &nominal, 4);
    assert_named(&d, EffectId::Coulomb, "coulomb_n", 5.29);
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
