//! The voltage drive (report 4.2.2) on logs of the independent reference
//! engine (`common::refsim`, its own motor law: armature current from the
//! voltage and the back-EMF, its own integrator, stick-slip and sensors):
//! a clean log names nothing, and an effect hidden from the nominal voltage
//! profile is named with its value within 15 % and the gap at least halved.

mod common;

use common::refsim::{mix_log, RigParams};
use common::*;
use env_core::{Actuation, EffectId};
use sysid::Options;
use sysid::{diagnose, Diagnosis};

fn diagnose_truth(truth: &RigParams, off: &[EffectId], seed: u64) -> Diagnosis {
    assert!(truth.voltage_drive);
    let d = diagnose(mix_log(truth, 30.0, seed), &nominal(Actuation::Voltage, off), None, &Options::default());
    print(&d);
    d
}

#[test]
fn clean_voltage_drive_logs_name_nothing() {
    for seed in 1..=2 {
        let d = diagnose_truth(&RigParams::thesis_voltage(), &[], seed);
        assert!(d.outcome.named.is_empty(), "seed {seed}: named {:?}", d.outcome.named);
    }
}

#[test]
fn back_emf_hidden_is_named() {
    // The voltage drive's own effect: without it the model's motor has no
    // speed-dependent braking.
    let d = diagnose_truth(&RigParams::thesis_voltage(), &[EffectId::BackEmf], 1);
    assert_single(&d, EffectId::BackEmf, 0.0592);
}

#[test]
fn coulomb_hidden_is_named() {
    let d = diagnose_truth(&RigParams::thesis_voltage(), &[EffectId::Coulomb], 1);
    assert_single(&d, EffectId::Coulomb, 5.29);
}

#[test]
fn voltage_dead_zone_hidden_is_named() {
    let d = diagnose_truth(&RigParams::thesis_voltage(), &[EffectId::DeadZone], 1);
    assert_single(&d, EffectId::DeadZone, 0.87);
}

#[test]
fn voltage_drive_balancing_logs_clean_and_with_the_delay_hidden() {
    let clean = diagnose_balancing(&RigParams::thesis_voltage(), &[], 20.0, 1);
    assert!(clean.outcome.named.is_empty(), "clean: named {:?}", clean.outcome.named);
    let floor = clean.gap_before.total();
    let d = diagnose_balancing(&RigParams::thesis_voltage(), &[EffectId::Delay], 20.0, 1);
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec!["delay"], "named {names:?}");
    assert_eq!(d.outcome.named[0].params["command_delay_samples"], 1.0);
    let (before, after) = (d.gap_before.total(), d.gap_after.total());
    eprintln!("RESULT voltage balancing, delay hidden: gap {before:.4} -> {after:.4}, clean {floor:.4}");
    assert!(after - floor <= 0.5 * (before - floor), "gap {before} -> {after} against the clean {floor}");
}

// Wrong values of effects that are on, on the voltage drive (issue 12, item
// 2, there for the current drive in refit.rs): each is corrected as a refit.

#[test]
fn voltage_drive_rail_friction_50_percent_high_is_refitted() {
    let mut truth = RigParams::thesis_voltage();
    truth.coulomb_n *= 1.5;
    truth.breakaway_n *= 1.5;
    let d = diagnose_truth(&truth, &[], 41);
    assert_refit(&d, EffectId::Coulomb, "coulomb_n", truth.coulomb_n);
}

#[test]
fn voltage_dead_zone_50_percent_high_is_refitted() {
    let mut truth = RigParams::thesis_voltage();
    truth.dead_zone_v = 0.87 * 1.5;
    let d = diagnose_truth(&truth, &[], 42);
    assert_refit(&d, EffectId::DeadZone, "dead_zone_voltage_v", truth.dead_zone_v);
}

#[test]
fn voltage_drive_delay_one_sample_long_is_refitted() {
    let truth = RigParams { command_delay_samples: 2, ..RigParams::thesis_voltage() };
    let d = diagnose_truth(&truth, &[], 43);
    assert_refit(&d, EffectId::Delay, "command_delay_samples", 2.0);
}

/// A back-EMF constant 30 % high, on the reference engine: on one voltage
/// drive, back-EMF and rail viscous friction are the same force
/// (k_e k_T / (r^2 R) x_dot), so the diagnosis either refits `back_emf` to
/// its value or names one of the pair and reports it ambiguous with the
/// experiment that separates them. A silent `viscous` is the failure.
#[test]
fn voltage_drive_back_emf_30_percent_high_is_refitted_or_reported_ambiguous_with_viscous() {
    let mut truth = RigParams::thesis_voltage();
    truth.back_emf_v_s_per_rad *= 1.3;
    let d = diagnose_truth(&truth, &[], 44);
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    eprintln!("RESULT back-EMF x1.3: named {:?}, ambiguous {:?}", d.outcome.named, d.outcome.ambiguous);
    assert_eq!(names.len(), 1, "named {names:?}");
    let pair = d.outcome.ambiguous.iter().find(|a| a.effects.iter().any(|e| e == "viscous") && a.effects.iter().any(|e| e == "back_emf"));
    match (names[0], pair) {
        ("back_emf", _) => {
            let k = d.outcome.named[0].params["back_emf_v_s_per_rad"];
            assert!((k - truth.back_emf_v_s_per_rad).abs() <= 0.15 * truth.back_emf_v_s_per_rad, "k_e fitted {k}, truth {}", truth.back_emf_v_s_per_rad);
        }
        ("viscous", Some(p)) => assert!(p.experiment.contains("current drive"), "{p:?}"),
        (other, p) => panic!("{other} named, the viscous / back-EMF ambiguity {p:?}"),
    }
    assert!(d.gap_after.total() <= 0.5 * d.gap_before.total(), "gap {} -> {}", d.gap_before.total(), d.gap_after.total());
}

/// An amplifier lag of 6 ms (off in the nominal) and one sample of delay
/// more than the nominal's (2 for 1), on the voltage drive, in a chirp
/// (issue 36, item 2: the delay was refitted to 3 samples, a Stribeck
/// velocity named as a stand-in, the lag reported as what the log cannot
/// identify). Fitted alone the delay absorbs the lag; the pair's joint fit
/// now tries every delay from the model's to the single fit, finds both
/// needed, and names the delay at 2: the lag follows. Seeds 1-3.
#[test]
fn an_amplifier_lag_and_a_longer_delay_are_both_named_from_a_voltage_chirp() {
    use sysid::{centering_gain_per_m, default_amplitude, excitation, Excitation};
    let truth = RigParams { command_delay_samples: 2, amp_time_constant_s: 0.006, ..RigParams::thesis_voltage() };
    let v = Actuation::Voltage;
    let pattern = excitation(Excitation::Chirp, default_amplitude(v), 30.0, truth.period_s);
    for seed in 1..=3 {
        let log = common::refsim::run_open_loop(&truth, &pattern, centering_gain_per_m(v), [0.0, 0.0, std::f64::consts::PI, 0.0], seed);
        let d = diagnose(log, &nominal(v, &[]), None, &Options::default());
        print(&d);
        let mut names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        names.sort();
        assert_eq!(names, ["amp_lag", "delay"], "seed {seed}: ambiguous {:?}", d.outcome.ambiguous);
        let value = |n: &str, k: &str| d.outcome.named.iter().find(|e| e.name == n).unwrap().params[k];
        let (delay, lag) = (value("delay", "command_delay_samples"), value("amp_lag", "amp_time_constant_s"));
        eprintln!("RESULT lag + delay, voltage chirp, seed {seed}: delay {delay} (2), lag {:.2} ms (6), gap {:.4} -> {:.4}", 1e3 * lag, d.gap_before.total(), d.gap_after.total());
        assert_eq!(delay, 2.0, "seed {seed}");
        assert!((lag - 0.006).abs() <= 0.2 * 0.006, "seed {seed}: lag {lag}");
        assert!(d.outcome.unidentifiable.iter().all(|u| u.effect != "amp_lag"), "seed {seed}: {:?}", d.outcome.unidentifiable);
    }
}
