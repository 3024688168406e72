//! Shared set-up of the identification tests: hide effects in the
//! simulator, diagnose the log against the profile without them.

#![allow(dead_code)]

use env_core::{Actuation, EffectId, Profile};
use sysid::main_key;
use sysid::ReplayMode;
use sysid::Options;
use sysid::{synthesize, truth_profile, Excitation, Hidden, SynthSpec};
use sysid::{diagnose, Diagnosis};

/// Report-rig in `actuation`, with `off` switched off: the nominal model.
pub fn nominal(actuation: Actuation, off: &[EffectId]) -> Profile {
    let mut p = Profile::report_rig();
    p.actuation = actuation;
    for id in off {
        p.set_on(*id, false);
    }
    p
}

/// Synthesizes a log with `hidden` effects and diagnoses it against `nominal`.
pub fn run(nominal: &Profile, hidden: &[&str], spec: &SynthSpec) -> Diagnosis {
    let hidden: Vec<Hidden> = hidden.iter().map(|h| Hidden::parse(h).unwrap()).collect();
    let truth = truth_profile(nominal, &hidden).unwrap();
    let log = synthesize(&truth, spec).unwrap();
    let d = diagnose(log, nominal, None, &Options::default());
    print(&d);
    d
}

/// A `seconds`-long balancing log of the reference engine under the
/// report's controller for its drive, with taps, diagnosed against the
/// nominal profile of that drive with `off` switched off. One place for the
/// current and the voltage drive: only the truth's drive differs.
pub fn diagnose_balancing(truth: &refsim::RigParams, off: &[EffectId], seconds: f64, seed: u64) -> Diagnosis {
    let actuation = if truth.voltage_drive { Actuation::Voltage } else { Actuation::Current };
    diagnose_balancing_against(truth, &nominal(actuation, off), seconds, seed)
}

/// [`diagnose_balancing`] against any nominal profile (a wrong value of an
/// effect that is on, for the refit tests).
pub fn diagnose_balancing_against(truth: &refsim::RigParams, nominal: &Profile, seconds: f64, seed: u64) -> Diagnosis {
    let log = refsim::balance_log(truth, seconds, &refsim::default_taps(seconds), seed);
    assert!(log.theta_rad.iter().all(|t| t.abs() < 0.3), "the reference rig fell");
    let d = diagnose(log, nominal, None, &Options::default());
    assert!(matches!(d.experiment.mode, ReplayMode::Shooting { .. }), "a balancing log is replayed as k-step predictions");
    print(&d);
    d
}

pub fn print(d: &Diagnosis) {
    for (i, r) in d.outcome.rounds.iter().enumerate() {
        for c in &r.candidates {
            eprintln!("round {i}: {:14} {:32} = {:10.5}  gain {:7.4}  bic {:10.1} {}", c.name, c.param, c.value, c.gain, c.bic_delta, if c.significant { "*" } else { "" });
        }
    }
    eprintln!("named: {:?}", d.outcome.named);
    eprintln!("gap before {:.4} after {:.4}", d.gap_before.total(), d.gap_after.total());
}

/// The fitted main parameter of a named effect.
pub fn fitted(d: &Diagnosis, id: EffectId) -> f64 {
    let key = main_key(id, d.nominal.actuation);
    let e = d.outcome.named.iter().find(|e| e.name == id.name()).unwrap_or_else(|| panic!("{} not named", id.name()));
    e.params[key]
}

/// Asserts the workflow named exactly `id`, recovered `truth` within 15 %,
/// and at least halved the gap.
pub fn assert_single(d: &Diagnosis, id: EffectId, truth: f64) {
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec![id.name()], "named {names:?}");
    let v = fitted(d, id);
    eprintln!("RESULT {}: fitted {v:.5}, truth {truth}, gap {:.4} -> {:.4}", id.name(), d.gap_before.total(), d.gap_after.total());
    assert!((v - truth).abs() <= 0.15 * truth.abs(), "{} fitted {v}, truth {truth}", id.name());
    assert!(d.gap_after.total() <= 0.5 * d.gap_before.total(), "gap {} -> {}", d.gap_before.total(), d.gap_after.total());
}

pub fn open_loop(actuation: Actuation) -> SynthSpec {
    SynthSpec::open_loop(Excitation::Mix, 30.0, actuation)
}
pub mod refsim;

/// Exactly `id` named, as a refit, its main parameter within 15 % of
/// `truth` (exactly, for whole numbers), not on a bound, the gap halved.
pub fn assert_refit(d: &Diagnosis, id: EffectId, key: &str, truth: f64) {
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec![id.name()], "named {names:?}");
    let e = &d.outcome.named[0];
    assert!(e.refit.is_some(), "{e:?} not marked as a refit");
    assert!(e.at_bound.is_none(), "{e:?} at its bound");
    let v = e.params[key];
    eprintln!("RESULT {}: {} ; fitted {v:.4}, truth {truth}, gap {:.5} -> {:.5}", id.name(), e.refit.as_deref().unwrap(), d.gap_before.total(), d.gap_after.total());
    assert!((v - truth).abs() <= 0.15 * truth.abs() + 1e-9, "{key} fitted {v}, truth {truth}");
    assert!(d.gap_after.total() <= 0.5 * d.gap_before.total(), "gap {} -> {}", d.gap_before.total(), d.gap_after.total());
}
