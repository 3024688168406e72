//! Implausible data is refused before it is fitted (issue 36, item 6):
//! commands beyond the amplifier (a unit error, x100), a cart answering the
//! command the wrong way round (u's sign flipped), x and theta swapped
//! (x = 3.14 m). The logs come from the independent reference engine (open
//! loop and balancing, both drives, several seeds), spoiled afterwards;
//! the same logs unspoiled raise nothing.

mod common;

use common::refsim::{balance_log, default_taps, mix_log, RigParams};
use common::nominal;
use env_core::{Actuation, Profile};
use sysid::{check_plausible, response_correlation, Log, Plausibility, WRONG_SIGN_CORRELATION};

fn both_drives() -> [(RigParams, Profile); 2] {
    [(RigParams::thesis(), nominal(Actuation::Current, &[])), (RigParams::thesis_voltage(), nominal(Actuation::Voltage, &[]))]
}

/// Open-loop (mixed excitation, pendulum hanging) and balancing logs of
/// both drives, seeds 1-3, with their nominal profile.
fn clean_logs() -> Vec<(String, Log, Profile)> {
    let mut logs = Vec::new();
    for (truth, nom) in both_drives() {
        for seed in 1..=3 {
            logs.push((format!("{:?} open loop, seed {seed}", nom.actuation), mix_log(&truth, 20.0, seed), nom.clone()));
            logs.push((format!("{:?} balancing, seed {seed}", nom.actuation), balance_log(&truth, 10.0, &default_taps(10.0), seed), nom.clone()));
        }
    }
    logs
}

fn errors_mention(p: &Plausibility, words: &[&str]) -> bool {
    p.errors.iter().any(|e| words.iter().all(|w| e.contains(w)))
}

/// The unspoiled logs: no error, no warning, and the cart follows the
/// command (correlation well above the wrong-sign threshold).
#[test]
fn clean_logs_of_the_reference_engine_raise_nothing() {
    for (name, log, nom) in clean_logs() {
        let p = check_plausible(&log, &nom);
        assert!(p.errors.is_empty() && p.warnings.is_empty(), "{name}: {p:?}");
        let r = response_correlation(&log, &nom).unwrap();
        eprintln!("RESULT {name}: correlation of u with the cart's acceleration {r:.2}");
        assert!(r > -WRONG_SIGN_CORRELATION, "{name}: {r}");
    }
}

/// u x100 (517 A on a 12 A amplifier in the issue): an error naming the
/// column, the limit and the scale it looks off by.
#[test]
fn a_command_a_hundred_times_too_large_is_an_error_naming_the_scale() {
    for (name, mut log, nom) in clean_logs() {
        log.u.iter_mut().for_each(|u| *u *= 100.0);
        let p = check_plausible(&log, &nom);
        assert!(errors_mention(&p, &["column \"u\"", "amplifier's limit", "x100"]), "{name}: {p:?}");
    }
}

/// u with its sign flipped: the cart accelerates against the command, in
/// open loop and in balancing alike.
#[test]
fn a_command_with_its_sign_flipped_is_an_error() {
    for (name, mut log, nom) in clean_logs() {
        log.u.iter_mut().for_each(|u| *u = -*u);
        let p = check_plausible(&log, &nom);
        eprintln!("RESULT flipped {name}: {:?}", response_correlation(&log, &nom));
        assert!(errors_mention(&p, &["column \"u\"", "against the command", "sign flipped"]), "{name}: {p:?}");
    }
}

/// x and theta swapped in a hanging log (x = 3.14 m): named as swapped.
/// x alone beyond the rail (2 m): an error naming the rail's range.
#[test]
fn swapped_x_and_theta_and_x_beyond_the_rail_are_errors() {
    for (truth, nom) in both_drives() {
        for seed in 1..=2 {
            let log = mix_log(&truth, 20.0, seed);
            let mut swapped = log.clone();
            std::mem::swap(&mut swapped.x_m, &mut swapped.theta_rad);
            let p = check_plausible(&swapped, &nom);
            assert!(errors_mention(&p, &["\"x\" and \"theta\" look swapped"]), "{p:?}");
            let mut off_rail = log.clone();
            off_rail.x_m.iter_mut().for_each(|x| *x += 2.0);
            let p = check_plausible(&off_rail, &nom);
            assert!(errors_mention(&p, &["column \"x\"", "beyond the rail", "-0.87..0.87 m"]), "{p:?}");
        }
    }
}

/// A command a little beyond the limit (one sample at 1.2 times it) is a
/// warning, not an error: a logged set-point the amplifier clipped.
#[test]
fn a_command_slightly_beyond_the_limit_is_a_warning() {
    let (truth, nom) = both_drives().into_iter().next().unwrap();
    let mut log = mix_log(&truth, 20.0, 1);
    log.u[500] = 1.2 * 12.0;
    let p = check_plausible(&log, &nom);
    assert!(p.errors.is_empty(), "{p:?}");
    assert!(p.warnings.iter().any(|w| w.contains("exceeds the amplifier's limit of 12 A")), "{p:?}");
}

/// Through the binary: `fit` refuses the x100 log with the finding (rc 1,
/// nothing written), before any fitting.
#[test]
fn fit_refuses_an_implausible_log_before_fitting() {
    let dir = std::env::temp_dir().join(format!("sysid-plausible-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut log = mix_log(&RigParams::thesis(), 10.0, 1);
    log.u.iter_mut().for_each(|u| *u *= 100.0);
    let csv = dir.join("x100.csv");
    sysid::write_csv(&csv, &log).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cartpend-sysid"))
        .args(["fit", "--data", csv.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(err.contains("not a log of this rig") && err.contains("x100") && err.contains("--allow-implausible"), "{err}");
    assert!(!out.join("summary.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}
