//! Pivot damping from balancing logs: the torque grows with the pendulum's
//! swing rate, which balancing with taps keeps at ~0.08 rad/s rms. Such a
//! log shows no pivot damping inside its search range (0-0.05 N m s/rad;
//! the held-out gain at 0.08, 160x the catalog's value, is 0.7 %), and the
//! report says so with the size it would need. Balancing while the cart
//! tracks a sine makes the pendulum swing at ~0.5 rad/s rms: that log names
//! pivot damping. Logs of the independent reference engine.

mod common;

use common::refsim::{balance_log_tracking, default_taps, RigParams, SineReference};
use common::*;
use env_core::{Actuation, EffectId, Profile};
use sysid::gap;
use sysid::Options;
use sysid::{synthesize, truth_profile, Hidden, SynthSpec};
use sysid::{diagnose, Diagnosis};

const SECONDS: f64 = 20.0;
/// 0.15 m every 1.5 s: the cart stays within +-0.3 m, the pendulum within 0.2 rad.
const SINE: SineReference = SineReference { amplitude_m: 0.15, period_s: 1.5 };

/// A tracking balancing log of `truth`, with taps, diagnosed against `nominal`.
fn diagnose_tracking(truth: &RigParams, nominal: &Profile, seed: u64) -> Diagnosis {
    let log = balance_log_tracking(truth, SECONDS, &default_taps(SECONDS), Some(SINE), seed);
    assert!(log.theta_rad.iter().all(|t| t.abs() < 0.3), "the reference rig fell");
    let d = diagnose(log, nominal, None, &Options::default());
    print(&d);
    d
}

/// Pivot damping of 0.04 N m s/rad (a stiff bearing, 80x the catalog's
/// value) missing from the model: named from the tracking log, within 15 %,
/// and the gap's excess over the true model's gap on the same log halved.
#[test]
fn pivot_damping_is_named_from_a_balancing_log_that_tracks_a_cart_sine() {
    let b = 0.04;
    let truth = RigParams { pivot_damping_n_m_s_per_rad: b, ..RigParams::thesis() };
    // report-rig has no pivot damping (the report's B = 0): switched on at the truth.
    let mut true_model = nominal(Actuation::Current, &[]);
    true_model.set_on(EffectId::PivotDamping, true);
    true_model.set("effects.pivot_damping.pivot_damping_n_m_s_per_rad", b).unwrap();
    for seed in [1, 2] {
        let d = diagnose_tracking(&truth, &nominal(Actuation::Current, &[]), seed);
        let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, vec!["pivot_damping"], "seed {seed}: named {names:?}");
        let v = fitted(&d, EffectId::PivotDamping);
        let floor = gap(&d.experiment, &true_model).total();
        let (before, after) = (d.gap_before.total(), d.gap_after.total());
        eprintln!("RESULT tracking, seed {seed}: pivot_damping fitted {v:.5}, truth {b}, gap {before:.4} -> {after:.4}, true model {floor:.4}");
        assert!((v - b).abs() <= 0.15 * b, "seed {seed}: fitted {v}, truth {b}");
        assert!(after - floor <= 0.5 * (before - floor), "seed {seed}: gap {before} -> {after} against the true model's {floor}");
    }
}

/// Clean tracking logs against report-rig, which has no pivot damping
/// (nor has the rig): nothing named over 10 noise seeds, pivot damping reported as
/// what this log cannot identify at its catalog size, and the size from
/// which the log shows it given, inside the search range.
#[test]
fn clean_tracking_logs_name_nothing_and_say_from_what_size_they_show_pivot_damping() {
    for seed in 1..=10 {
        let d = diagnose_tracking(&RigParams::thesis(), &nominal(Actuation::Current, &[]), seed);
        assert!(d.outcome.named.is_empty(), "seed {seed}: named {:?}", d.outcome.named);
        let u = d.outcome.unidentifiable.iter().find(|u| u.effect == "pivot_damping").expect("pivot_damping not reported");
        eprintln!("RESULT clean tracking, seed {seed}: pivot_damping change {:.4} % at {}, shows from {:?}", 100.0 * u.change, u.typical, u.shows_from);
        let from = u.shows_from.unwrap_or_else(|| panic!("seed {seed}: a tracking log shows no pivot damping in its range: {u:?}"));
        assert!(from < u.search_high, "seed {seed}: {u:?}");
    }
}

/// The second source: the simulator's own tracking balancing log
/// (`cartpend sysid synth --excitation balance --track-sine 0.15,1.5`,
/// the set-point ramped in as `cartpend deploy --track-sine` ramps it),
/// pivot damping of 0.04 N m s/rad hidden: named within 15 %.
#[test]
fn pivot_damping_is_named_from_the_simulators_own_tracking_log() {
    let nominal = nominal(Actuation::Current, &[]);
    let truth = truth_profile(&nominal, &[Hidden::parse("pivot_damping=pivot_damping_n_m_s_per_rad=0.04").unwrap()]).unwrap();
    let spec = SynthSpec { track_sine: Some(env_core::Reference { amplitude_m: 0.15, period_s: 1.5 }), ..SynthSpec::balance(SECONDS) };
    let log = synthesize(&truth, &spec).unwrap();
    assert!(log.theta_rad.iter().all(|t| t.abs() < 0.3), "the simulated rig fell");
    let d = diagnose(log, &nominal, None, &Options::default());
    print(&d);
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec!["pivot_damping"], "named {names:?}");
    let v = fitted(&d, EffectId::PivotDamping);
    eprintln!("RESULT synth tracking: pivot_damping fitted {v:.5}, truth 0.04, gap {:.4} -> {:.4}", d.gap_before.total(), d.gap_after.total());
    assert!((v - 0.04).abs() <= 0.15 * 0.04, "fitted {v}");
}
