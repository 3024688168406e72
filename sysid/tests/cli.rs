//! The binary end to end: synth a log with a hidden effect, fit it, read the outputs.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cartpend-sysid"))
}

#[test]
fn synth_then_fit_writes_summary_profile_report_and_plots() {
    let dir = std::env::temp_dir().join(format!("sysid-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Nominal: report-rig without its command delay; the log has a 2-sample delay.
    let mut nominal = env_core::Profile::report_rig();
    nominal.set_on(env_core::EffectId::Delay, false);
    let nominal_path = dir.join("nominal.toml");
    std::fs::write(&nominal_path, nominal.to_toml_string()).unwrap();
    let log = dir.join("log.csv");
    let st = bin()
        .args(["synth", "--model", nominal_path.to_str().unwrap(), "--hide", "delay=command_delay_samples=2", "--seconds", "20", "--out", log.to_str().unwrap()])
        .status()
        .unwrap();
    assert!(st.success());
    let out = dir.join("out");
    let st = bin()
        .args(["fit", "--data", log.to_str().unwrap(), "--model", nominal_path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .status()
        .unwrap();
    assert!(st.success());
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["named_effects"][0]["name"], "delay");
    assert_eq!(summary["named_effects"][0]["params"]["command_delay_samples"], 2.0);
    for ch in ["x_m", "theta_rad"] {
        let (b, a) = (summary["gap_before"][ch]["rms"].as_f64().unwrap(), summary["gap_after"][ch]["rms"].as_f64().unwrap());
        assert!(a < b, "{ch}: {b} -> {a}");
    }
    // Issue 36, item 8: the floor, the excess over it before and after, the rule on it.
    let num = |k: &str| summary[k].as_f64().unwrap_or_else(|| panic!("{k}: {}", summary[k]));
    let (floor, before, after) = (num("gap_total_floor"), num("gap_total_before"), num("gap_total_after"));
    assert!(floor > 0.0 && floor < after && after < before, "floor {floor}, gap {before} -> {after}");
    assert!((num("excess_before") - (before - floor)).abs() < 1e-12 && (num("excess_after") - (after - floor)).abs() < 1e-12);
    assert!(num("excess_closed") >= 0.5, "excess closed {}", num("excess_closed"));
    assert!(summary["rule"].as_str().unwrap().contains("excess after <= excess before / 2"));
    let profile = env_core::Profile::from_path(&out.join("profile.toml")).unwrap();
    assert!(profile.is_on(env_core::EffectId::Delay));
    for f in ["report.md", "replay.svg", "residual_by_region.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 100, "{f}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("near-zero velocity") && md.contains("reversals") && md.contains("large angles"));
    assert!(md.contains("## Floor and excess") && md.contains("Excess over it: **"), "{md}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn model_accepts_a_builtin_name_and_every_subcommand_has_help() {
    for args in [vec!["--help"], vec!["fit", "--help"], vec!["synth", "--help"], vec!["design", "--help"], vec!["report-tables", "--help"]] {
        assert!(bin().args(&args).output().unwrap().status.success(), "{args:?}");
    }
    let dir = std::env::temp_dir().join(format!("sysid-cli-b-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("clean.csv");
    assert!(bin().args(["synth", "--model", "report-rig", "--seconds", "5", "--out", log.to_str().unwrap()]).status().unwrap().success());
    let bad = bin().args(["fit", "--data", log.to_str().unwrap(), "--model", "no-such-rig", "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("\"no-such-rig\" is not a built-in profile"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `design`: the Coulomb / dead-zone pair gets pulses and coast-downs, pure
/// feedforward (zero command while the cart still slides), checked on both
/// members' rigs, with its envelope in design.json; a model whose soft
/// limit leaves no room is refused with nothing written; the pivot pair
/// gets a free swing (no command, swinging from 0.3 rad).
#[test]
fn design_describes_and_simulates_the_separating_experiments() {
    use sysid::{read_csv, Repair};
    let dir = std::env::temp_dir().join(format!("sysid-cli-design-{}", std::process::id()));
    let out = bin().args(["design", "--for", "coulomb,dead_zone", "--seconds", "10", "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("1. coulomb + dead_zone: a coast-down"), "{text}");
    assert!(text.contains("pure feedforward") && text.contains("stop the run by hand if the cart passes"), "{text}");
    let log = read_csv(&dir.join("design-1-coulomb+dead_zone.csv"), Repair::default()).unwrap();
    // pure feedforward: between pulses the command is exactly zero while the cart still slides
    let coasts = (0..log.len() - 5).filter(|&i| log.u[i..i + 5].iter().all(|u| *u == 0.0) && (log.x_m[i + 5] - log.x_m[i]).abs() > 1e-3).count();
    assert!(coasts > 0, "no stretch of zero command with the cart moving");
    let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("design.json")).unwrap()).unwrap();
    let run = &record["runs"][0];
    assert_eq!(run["feedforward"], true);
    assert!(run["envelope"]["simulated_max_abs_x_m"].as_f64().unwrap() <= 0.25, "{run}");
    let checks = run["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 2);
    assert!(checks.iter().all(|c| c["separated"] == true), "{checks:?}");

    // single effects' runs (the mix of pulses and ramps, pulses, a rest) are checked for the envelope too
    let out = bin().args(["design", "--for", "viscous,delay,angle_offset", "--seconds", "20", "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let record: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("design.json")).unwrap()).unwrap();
    let runs = record["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3);
    for run in runs {
        let reach = run["envelope"]["simulated_max_abs_x_m"].as_f64().unwrap();
        assert!(reach <= 0.25 && run["checks"].as_array().unwrap().is_empty(), "{run}");
    }
    assert_eq!(runs[2]["envelope"]["max_abs_command"], 0.0);

    // a soft limit too tight for any schedule: refused, and the folder's files are left as they were
    let rig = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../env-core/profiles/report-rig.toml")).unwrap();
    let tight = dir.join("tight.toml");
    std::fs::write(&tight, rig.replace("soft_limit_m = 0.5 ", "soft_limit_m = 0.004 ")).unwrap();
    let before = std::fs::read(dir.join("design-1-coulomb+dead_zone.csv")).unwrap();
    let bad = bin().args(["design", "--for", "coulomb,dead_zone", "--seconds", "10", "--model", tight.to_str().unwrap(), "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("no schedule keeps the cart within 0.002 m") && err.contains("0.05 s pulses"), "{err}");
    assert_eq!(std::fs::read(dir.join("design-1-coulomb+dead_zone.csv")).unwrap(), before);

    let out = bin().args(["design", "--for", "pivot_damping,pivot_coulomb", "--seconds", "20", "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success());
    let log = read_csv(&dir.join("design-1-pivot_damping+pivot_coulomb.csv"), Repair::default()).unwrap();
    assert!(log.u.iter().all(|u| u.abs() < 1e-9));
    let from_hanging = |th: f64| (th - std::f64::consts::PI).sin().atan2((th - std::f64::consts::PI).cos()).abs();
    let swing = log.theta_rad.iter().take(200).fold(0.0f64, |m, th| m.max(from_hanging(*th)));
    assert!((0.25..0.35).contains(&swing), "swing {swing}");

    let bad = bin().args(["design", "--for", "coulomb,frictionn"]).output().unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("--for \"frictionn\": unknown effect; allowed: viscous"), "{err}");
    let bad = bin().args(["design", "--for", "coulomb", "--seconds", "NaN"]).output().unwrap();
    assert!(!bad.status.success() && String::from_utf8_lossy(&bad.stderr).contains("--seconds NaN: allowed (0, 3600]"));
    std::fs::remove_dir_all(&dir).ok();
}
