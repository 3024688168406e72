//! Balancing logs of the independent reference engine (closed loop, the
//! report's controller, taps off any segment grid): one effect hidden from
//! the nominal model is named, its main parameter recovered within 15 %,
//! and the gap's excess over the clean log's gap at least halved.

mod common;

use common::refsim::{balance_log, default_taps, RigParams};
use common::*;
use env_core::{Actuation, EffectId};
use sysid::experiment::Experiment;
use sysid::replay::ReplayMode;
use sysid::select::Options;
use sysid::workflow::{diagnose, Diagnosis};

const SECONDS: f64 = 20.0;

fn diagnose_truth(truth: &RigParams, off: &[EffectId], seed: u64) -> Diagnosis {
    let log = balance_log(truth, SECONDS, &default_taps(SECONDS), seed);
    assert!(log.theta_rad.iter().all(|t| t.abs() < 0.3), "the reference rig fell");
    let d = diagnose(log, &nominal(Actuation::Current, off), None, &Options::default());
    assert!(matches!(d.experiment.mode, ReplayMode::Shooting { .. }), "a balancing log is replayed as k-step predictions");
    print(&d);
    d
}

/// The gap of a clean balancing log with the full nominal model: the floor
/// a correct model reaches, the same for every test here.
fn clean_gap() -> f64 {
    static GAP: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *GAP.get_or_init(|| {
        let log = balance_log(&RigParams::thesis(), SECONDS, &default_taps(SECONDS), 1);
        let nominal = nominal(Actuation::Current, &[]);
        let mode = ReplayMode::Shooting { horizon: sysid::workflow::DEFAULT_HORIZON_SAMPLES };
        let exp = sysid::replay::TimeSeries::new(log, mode, &nominal);
        sysid::experiment::gap(&exp, &nominal).total()
    })
}

fn assert_found(d: &Diagnosis, id: EffectId, truth: f64, floor: f64) {
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec![id.name()], "named {names:?}");
    let v = fitted(d, id);
    let (before, after) = (d.gap_before.total(), d.gap_after.total());
    eprintln!("RESULT {}: fitted {v:.5}, truth {truth}, gap {before:.4} -> {after:.4}, clean floor {floor:.4}", id.name());
    assert!((v - truth).abs() <= 0.15 * truth.abs(), "{} fitted {v}, truth {truth}", id.name());
    assert!(after - floor <= 0.5 * (before - floor), "gap {before} -> {after} against the floor {floor}");
}

#[test]
fn clean_balancing_logs_name_nothing() {
    for seed in 1..=3 {
        let d = diagnose_truth(&RigParams::thesis(), &[], seed);
        assert!(d.outcome.named.is_empty(), "seed {seed}: named {:?}", d.outcome.named);
        let noise = d.experiment.floors()[1];
        let theta = d.gap_before.channel("theta_rad").unwrap().rms;
        assert!(theta < 1.5 * noise, "seed {seed}: the true model's angle gap {theta:.2e} is not at the noise {noise:.2e}");
    }
}

#[test]
fn angle_offset() {
    let truth = RigParams { angle_offset_rad: 0.02, ..RigParams::thesis() };
    let d = diagnose_truth(&truth, &[EffectId::AngleOffset], 1);
    assert_found(&d, EffectId::AngleOffset, 0.02, clean_gap());
}

#[test]
fn delay() {
    let truth = RigParams { command_delay_samples: 2, ..RigParams::thesis() };
    let d = diagnose_truth(&truth, &[EffectId::Delay], 1);
    assert_found(&d, EffectId::Delay, 2.0, clean_gap());
}

#[test]
fn dead_zone() {
    let truth = RigParams { dead_zone_a: 0.5, ..RigParams::thesis() };
    let d = diagnose_truth(&truth, &[EffectId::DeadZone], 1);
    assert_found(&d, EffectId::DeadZone, 0.5, clean_gap());
}

#[test]
fn coulomb() {
    // Coulomb hidden: the nominal model keeps the breakaway (stiction) only.
    let d = diagnose_truth(&RigParams::thesis(), &[EffectId::Coulomb], 1);
    assert_found(&d, EffectId::Coulomb, 5.29, clean_gap());
}
