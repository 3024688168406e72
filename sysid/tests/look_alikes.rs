//! Look-alike pairs on logs of the independent reference engine: either
//! both named right, or reported as ambiguous with the experiment that
//! separates them, in summary.json and report.md.

mod common;

use common::refsim::{mix_log, RigParams};
use env_core::{EffectId, Profile};
use sysid::Options;
use sysid::diagnose;

/// Coulomb friction and a 1 A dead zone both missing from the nominal
/// (issue 12: Coulomb used to absorb the dead zone, 7.55 N, silently). The
/// mixed log holds coast-downs (zero command while the cart slides), which
/// separate the two: the joint fit of the pair says both are needed, and
/// both are named at their true values. (Before, the Coulomb candidate was
/// capped at the breakaway already on and named at its single fit, where it
/// had absorbed the dead zone: neither the truth nor an ambiguity came out.)
#[test]
fn coulomb_and_dead_zone_both_missing_are_both_named_from_a_log_with_coast_downs() {
    let mut truth = RigParams::thesis();
    truth.dead_zone_a = 1.0;
    let mut nominal = Profile::report_rig();
    nominal.set_on(EffectId::Coulomb, false);
    nominal.set_on(EffectId::DeadZone, false);
    let d = diagnose(mix_log(&truth, 30.0, 21), &nominal, None, &Options::default());
    common::print(&d);
    let mut names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    names.sort();
    assert_eq!(names, ["coulomb", "dead_zone"], "ambiguous {:?}", d.outcome.ambiguous);
    let dz = d.outcome.named.iter().find(|e| e.name == "dead_zone").unwrap().params["dead_zone_current_a"];
    let fc = d.outcome.named.iter().find(|e| e.name == "coulomb").unwrap().params["coulomb_n"];
    assert!((dz - 1.0).abs() < 0.15 && (fc - truth.coulomb_n).abs() < 0.15 * truth.coulomb_n, "dead zone {dz} A, coulomb {fc} N");
    assert!(d.gap_after.total() <= 0.5 * d.gap_before.total());
}

/// A dead zone refit where Coulomb is the better single fit: the joint fit
/// of the pair leaves Coulomb where it was, so the dead zone is named.
#[test]
fn a_wrong_dead_zone_is_not_taken_for_friction() {
    let mut truth = RigParams::thesis();
    truth.dead_zone_a = 1.5;
    let mut nominal = Profile::report_rig();
    nominal.set("effects.dead_zone.dead_zone_current_a", 1.0).unwrap();
    let d = diagnose(mix_log(&truth, 30.0, 22), &nominal, None, &Options::default());
    common::print(&d);
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, ["dead_zone"]);
}

/// Voltage drive: back-EMF and extra viscous friction are the same force
/// (k_e k_T / (r^2 R) x_dot); the summary and report must say so.
#[test]
fn viscous_and_back_emf_are_reported_ambiguous_in_summary_and_report() {
    let dir = std::env::temp_dir().join(format!("sysid-lookalike-{}", std::process::id()));
    let bin = env!("CARGO_BIN_EXE_cartpend-sysid");
    let mut nominal = Profile::report_rig();
    nominal.actuation = env_core::Actuation::Voltage;
    nominal.set_on(EffectId::BackEmf, false);
    std::fs::create_dir_all(&dir).unwrap();
    let nom = dir.join("nominal.toml");
    std::fs::write(&nom, nominal.to_toml_string()).unwrap();
    let log = dir.join("log.csv");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(bin).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    run(&["synth", "--model", nom.to_str().unwrap(), "--hide", "back_emf", "--seconds", "20", "--out", log.to_str().unwrap()]);
    let out = dir.join("out");
    run(&["fit", "--data", log.to_str().unwrap(), "--model", nom.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let amb = s["ambiguous"].as_array().unwrap();
    assert!(!amb.is_empty(), "no ambiguity: {:#}", s["named_effects"]);
    let pair: Vec<&str> = amb[0]["effects"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(pair.contains(&"viscous") && pair.contains(&"back_emf"), "{pair:?}");
    assert!(amb[0]["experiment"].as_str().unwrap().contains("current drive"));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Ambiguous: `viscous` or `back_emf`") || md.contains("Ambiguous: `back_emf` or `viscous`"), "report.md lacks the ambiguity");
    std::fs::remove_dir_all(&dir).ok();
}
