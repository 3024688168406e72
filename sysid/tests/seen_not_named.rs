//! Issue 36, item 5: no silent misses. An effect whose fit the data
//! support but whose gain is short of the naming rule is reported as seen,
//! not named, with its value and gains, in summary.json and report.md.

mod common;

use common::refsim::{mix_log, RigParams};
use env_core::{EffectId, Profile};
use sysid::{diagnose, write_time_series, Options};

/// Coulomb friction and stiction both missing from the nominal, a 30 s
/// mixed log of the reference engine (`examples/seed_cases.rs` writes
/// seeds 1-4). Coulomb is named on every seed; the breakaway is fitted
/// right on every seed, and named only where its held-out gain reaches the
/// 10 % rule (seed 1). Before, on seeds 2 and 3 (gains 5.1 % held out and
/// 9.7 % in sample, BIC deltas 1246 and 2441) it was reported nowhere: now
/// it is seen, not named, with its value within 1 % of the truth.
#[test]
fn a_breakaway_fitted_right_but_short_of_the_rule_is_reported_seen_not_named() {
    let truth = RigParams::thesis();
    let mut nominal = Profile::report_rig();
    nominal.set_on(EffectId::Coulomb, false);
    nominal.set_on(EffectId::Stiction, false);
    let mut seen_on = vec![];
    for seed in 1..=3 {
        let d = diagnose(mix_log(&truth, 30.0, seed), &nominal, None, &Options::default());
        common::print(&d);
        let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names[0], "coulomb", "seed {seed}: named {names:?}");
        let named = d.outcome.named.iter().find(|e| e.name == "stiction").map(|e| e.params["breakaway_n"]);
        let seen = d.outcome.seen_not_named.iter().find(|s| s.effect == "stiction");
        let fitted = match (named, seen) {
            (Some(v), None) => v,
            (None, Some(s)) => {
                eprintln!("RESULT seed {seed}: stiction seen, not named: {:.4} N, gain {:.1} % ({}), in sample {:.1} %, BIC {:.0}: {}", s.value, 100.0 * s.gain, if s.held_out { "held out" } else { "in sample" }, 100.0 * s.in_sample_gain, s.bic_delta, s.why);
                assert!(s.gain < d.outcome.min_gain && s.bic_delta > 0.0, "seed {seed}: {s:?}");
                assert_eq!(s.param, "breakaway_n");
                seen_on.push(seed);
                s.value
            }
            other => panic!("seed {seed}: stiction named and seen, or neither (a silent miss): {other:?}"),
        };
        assert!((fitted - truth.breakaway_n).abs() <= 0.01 * truth.breakaway_n, "seed {seed}: breakaway {fitted} N");
        if seed == 2 {
            assert_written(&d);
        }
    }
    assert!(!seen_on.is_empty(), "every seed named stiction: the case no longer tests the report");
}

/// summary.json's `seen_not_named` and report.md's "Seen, not named" hold the entry.
fn assert_written(d: &sysid::Diagnosis) {
    let dir = std::env::temp_dir().join(format!("sysid-seen-{}", std::process::id()));
    write_time_series(&dir, d, "coulomb-stiction-missing-s2.csv", "report-rig", 0.0).unwrap();
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let seen = s["seen_not_named"].as_array().unwrap();
    let e = seen.iter().find(|e| e["effect"] == "stiction").unwrap_or_else(|| panic!("summary.json: {seen:?}"));
    for key in ["value", "gain", "in_sample_gain", "bic_delta"] {
        assert!(e[key].as_f64().is_some_and(f64::is_finite), "{key}: {e}");
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let section = md.split("## Seen, not named").nth(1).expect("report.md lacks 'Seen, not named'");
    assert!(section.lines().any(|l| l.starts_with("| stiction | breakaway_n = 5.7")), "{section}");
    std::fs::remove_dir_all(&dir).ok();
}
