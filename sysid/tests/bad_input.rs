//! Bad and implausible input through the binary: a clear error naming the
//! field and its allowed range (rc != 0), never a panic or a silent success.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_cartpend-sysid"))
}

fn tmp(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sysid-bad-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn fit(data: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut c = bin();
    c.args(["fit", "--data", data.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet", "--max-effects", "1"]);
    c.args(extra);
    c.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A clean synthesized log, `seconds` long.
fn clean_log(dir: &Path, seconds: &str) -> PathBuf {
    let log = dir.join("clean.csv");
    let o = bin().args(["synth", "--seconds", seconds, "--excitation", "steps", "--out", log.to_str().unwrap()]).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    log
}

/// The log with one cell replaced (data row `row`, 0-based, column `col`).
fn with_cell(src: &Path, dst: &Path, row: usize, col: usize, cell: &str) {
    let text = std::fs::read_to_string(src).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[row + 1].split(',').map(String::from).collect();
    f[col] = cell.into();
    lines[row + 1] = f.join(",");
    std::fs::write(dst, lines.join("\n") + "\n").unwrap();
}

#[test]
fn synth_refuses_zero_and_nan_seconds() {
    let d = tmp("synth");
    for s in ["0", "nan", "-3", "inf", "0.01"] {
        let o = bin().args(["synth", &format!("--seconds={s}"), "--out", d.join("x.csv").to_str().unwrap()]).output().unwrap();
        assert!(!o.status.success(), "--seconds {s} accepted");
        assert!(stderr(&o).contains("--seconds"), "{s}: {}", stderr(&o));
        assert!(!d.join("x.csv").exists(), "--seconds {s} wrote a file");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn synth_refuses_a_bad_track_sine_naming_its_part_and_range() {
    let d = tmp("track");
    let out = d.join("x.csv");
    let cases = [
        ("nan,1.5", "--track-sine amplitude NaN: allowed (0, 0.3]"),
        ("0.5,1.5", "--track-sine amplitude 0.5: allowed (0, 0.3]"),
        ("0.15,inf", "--track-sine period inf: allowed [1, 3600]"),
        ("0.15,0.5", "--track-sine period 0.5: allowed [1, 3600]"),
        ("0.15", "expected AMPLITUDE_M,PERIOD_S"),
    ];
    for (spec, message) in cases {
        let o = bin().args(["synth", "--excitation", "balance", "--seconds", "2", &format!("--track-sine={spec}"), "--out", out.to_str().unwrap()]).output().unwrap();
        assert!(!o.status.success() && stderr(&o).contains(message), "{spec}: {}", stderr(&o));
        assert!(!out.exists(), "--track-sine {spec} wrote a file");
    }
    let o = bin().args(["synth", "--excitation", "steps", "--track-sine", "0.15,1.5", "--out", out.to_str().unwrap()]).output().unwrap();
    assert!(!o.status.success() && stderr(&o).contains("only with --excitation balance"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn fit_refuses_nan_min_gain() {
    let d = tmp("gain");
    let log = clean_log(&d, "3");
    for g in ["nan", "-0.1", "1.5"] {
        let o = fit(&log, &d.join("out"), &[&format!("--min-gain={g}")]);
        assert!(!o.status.success(), "--min-gain {g} accepted");
        assert!(stderr(&o).contains("--min-gain") && stderr(&o).contains("allowed"), "{}", stderr(&o));
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn non_finite_and_huge_values_fail_naming_row_and_column() {
    let d = tmp("inf");
    let log = clean_log(&d, "3");
    for (col, cell, name) in [(2, "inf", "x"), (3, "inf", "theta"), (4, "inf", "x_dot"), (2, "1e300", "x"), (3, "1e10", "theta")] {
        let bad = d.join("bad.csv");
        with_cell(&log, &bad, 100, col, cell);
        let o = fit(&bad, &d.join("out"), &[]);
        assert!(!o.status.success(), "{cell} in {name} accepted: {}", stderr(&o));
        let e = stderr(&o);
        assert!(e.contains("row 102") && e.contains(&format!("\"{name}\"")), "{cell} in {name}: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn constant_time_with_repair_all_is_an_error() {
    let d = tmp("const");
    let text = "t,u,x,theta\n".to_string() + &"1.0,0,0,3.14\n".repeat(50);
    let f = d.join("const.csv");
    std::fs::write(&f, text).unwrap();
    let o = fit(&f, &d.join("out"), &["--repair", "all"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("1 rows after dropping 49 duplicate"), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn an_empty_file_says_so() {
    let d = tmp("empty");
    let f = d.join("empty.csv");
    std::fs::write(&f, "").unwrap();
    let o = fit(&f, &d.join("out"), &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("the file is empty"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_sample_rate_unlike_the_profile_is_refused() {
    let d = tmp("rate");
    let text = "t,u,x,theta\n".to_string() + &(0..400).map(|i| format!("{},0,0,3.14\n", i as f64 * 0.01)).collect::<String>();
    let f = d.join("100hz.csv");
    std::fs::write(&f, text).unwrap();
    let o = fit(&f, &d.join("out"), &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("control_period_s") && stderr(&o).contains("0.01"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn repairs_are_recorded_in_summary_and_report() {
    let d = tmp("repair");
    let log = clean_log(&d, "3");
    let bad = d.join("nan.csv");
    with_cell(&log, &bad, 200, 3, "nan");
    let out = d.join("out");
    let o = fit(&bad, &out, &["--repair", "interpolate-nan"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let reps = s["repairs"].as_array().unwrap();
    assert_eq!(reps.len(), 1, "{reps:?}");
    assert!(reps[0].as_str().unwrap().contains("row 202: theta"), "{reps:?}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("Repairs made to the data") && md.contains("row 202: theta"));
    assert!(md.contains("noise floor"));
    assert!(s["noise_floor"]["theta_rad"].as_f64().unwrap() > 0.0);
    std::fs::remove_dir_all(&d).ok();
}
