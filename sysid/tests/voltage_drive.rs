//! The voltage drive (report 4.2.2) on logs of the independent reference
//! engine (`common::refsim`, its own motor law: armature current from the
//! voltage and the back-EMF, its own integrator, stick-slip and sensors):
//! a clean log names nothing, and an effect hidden from the nominal voltage
//! profile is named with its value within 15 % and the gap at least halved.

mod common;

use common::refsim::{mix_log, RigParams};
use common::*;
use env_core::{Actuation, EffectId};
use sysid::select::Options;
use sysid::workflow::{diagnose, Diagnosis};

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
