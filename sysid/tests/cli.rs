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
    let profile = env_core::Profile::from_path(&out.join("profile.toml")).unwrap();
    assert!(profile.is_on(env_core::EffectId::Delay));
    for f in ["report.md", "replay.svg", "residual_by_region.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 100, "{f}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("near-zero velocity") && md.contains("reversals") && md.contains("large angles"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn model_accepts_a_builtin_name_and_every_subcommand_has_help() {
    for args in [vec!["--help"], vec!["fit", "--help"], vec!["synth", "--help"], vec!["report-tables", "--help"]] {
        assert!(bin().args(&args).output().unwrap().status.success(), "{args:?}");
    }
    let dir = std::env::temp_dir().join(format!("sysid-cli-b-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("clean.csv");
    assert!(bin().args(["synth", "--model", "report-rig", "--seconds", "5", "--out", log.to_str().unwrap()]).status().unwrap().success());
    let bad = bin().args(["fit", "--data", log.to_str().unwrap(), "--model", "no-such-rig", "--out", dir.to_str().unwrap()]).output().unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown built-in profile"));
    std::fs::remove_dir_all(&dir).ok();
}
