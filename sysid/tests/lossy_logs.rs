//! Logs with lost samples (a lossy link: the rig's CSV then has gaps in
//! `t`). Without a repair they are refused with the repair's name; with
//! `--repair fill-gaps` the lost rows are filled, held out of the
//! comparison, and identification works as on the complete log. Data from
//! the independent reference engine (tests/common/refsim.rs).

mod common;

use common::refsim::{mix_log, RigParams};
use env_core::{EffectId, Profile};
use sysid::{read_csv_from, Log, Repair};
use sysid::Options;
use sysid::diagnose;

/// The log as CSV text with about `fraction` of its rows lost (runs of 1-3,
/// never the first 40, which the start-state fit reads), from `seed`.
fn lossy_csv(log: &Log, fraction: f64, seed: u64) -> (String, usize) {
    let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut next = || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let xd = log.x_dot_m_s.clone().unwrap_or(vec![0.0; log.len()]);
    let thd = log.theta_dot_rad_s.clone().unwrap_or(vec![0.0; log.len()]);
    let mut s = String::from("t,u,x,theta,x_dot,theta_dot\n");
    let (mut i, mut lost) = (0, 0);
    while i < log.len() {
        if i >= 40 && i + 4 < log.len() && next() < fraction / 2.0 {
            let run = 1 + (next() * 3.0) as usize;
            i += run;
            lost += run;
            continue;
        }
        s.push_str(&format!("{},{},{},{},{},{}\n", log.t_s[i], log.u[i], log.x_m[i], log.theta_rad[i], xd[i], thd[i]));
        i += 1;
    }
    (s, lost)
}

fn fill_gaps() -> Repair {
    Repair::parse("fill-gaps").unwrap()
}

#[test]
fn a_gap_is_refused_naming_the_repair_and_filled_when_asked() {
    let full = mix_log(&RigParams::thesis(), 5.0, 1);
    let (csv, lost) = lossy_csv(&full, 0.05, 1);
    assert!(lost > 10, "lost {lost}");
    let e = read_csv_from(csv.as_bytes(), Repair::default()).unwrap_err().to_string();
    assert!(e.contains("gap of") && e.contains("--repair fill-gaps"), "{e}");
    let log = read_csv_from(csv.as_bytes(), fill_gaps()).unwrap();
    assert_eq!(log.len(), full.len(), "every lost row filled");
    assert_eq!(log.filled.iter().filter(|f| **f).count(), lost);
    assert!(log.repairs.iter().all(|r| r.contains("lost sample")), "{:?}", log.repairs);
    for i in 0..log.len() {
        assert!((log.t_s[i] - full.t_s[i]).abs() < 1e-9, "row {i}: t {} vs {}", log.t_s[i], full.t_s[i]);
        if !log.is_filled(i) {
            assert_eq!((log.x_m[i], log.theta_rad[i], log.u[i]), (full.x_m[i], full.theta_rad[i], full.u[i]), "row {i}");
        } else {
            assert_eq!(log.u[i], log.u[i - 1], "row {i}: the command is held");
        }
    }
}

#[test]
fn a_gap_of_a_fraction_of_a_period_or_too_long_is_not_filled() {
    let full = mix_log(&RigParams::thesis(), 2.0, 2);
    let row = |i: usize| format!("{},{},{},{}\n", full.t_s[i], full.u[i], full.x_m[i], full.theta_rad[i]);
    let mut half = String::from("t,u,x,theta\n");
    (0..60).for_each(|i| half.push_str(&row(i)));
    half.push_str(&format!("{},0,0,0\n", full.t_s[59] + 0.0075));
    let e = read_csv_from(half.as_bytes(), fill_gaps()).unwrap_err().to_string();
    assert!(e.contains("gap of"), "{e}");
    let mut long = String::from("t,u,x,theta\n");
    (0..60).chain(90..120).for_each(|i| long.push_str(&row(i)));
    let e = read_csv_from(long.as_bytes(), fill_gaps()).unwrap_err().to_string();
    assert!(e.contains("up to 20"), "{e}");
}

/// Rail friction 50 % high, 5 % of the samples lost: the same refit as on
/// the complete log, and a clean lossy log names nothing.
#[test]
fn identification_on_a_lossy_log_matches_the_complete_log() {
    let mut p = RigParams::thesis();
    p.coulomb_n *= 1.5;
    p.breakaway_n *= 1.5;
    let full = mix_log(&p, 30.0, 1);
    let (csv, _) = lossy_csv(&full, 0.05, 3);
    let log = read_csv_from(csv.as_bytes(), fill_gaps()).unwrap();
    let d = diagnose(log, &Profile::report_rig(), None, &Options::default());
    common::print(&d);
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec![EffectId::Coulomb.name()], "named {names:?}");
    let v = d.outcome.named[0].params["coulomb_n"];
    assert!((v - p.coulomb_n).abs() <= 0.15 * p.coulomb_n, "coulomb_n {v}, truth {}", p.coulomb_n);
    assert!(d.gap_after.total() <= 0.5 * d.gap_before.total());

    let clean = mix_log(&RigParams::thesis(), 20.0, 105);
    let (csv, _) = lossy_csv(&clean, 0.05, 4);
    let d = diagnose(read_csv_from(csv.as_bytes(), fill_gaps()).unwrap(), &Profile::report_rig(), None, &Options::default());
    assert!(d.outcome.named.is_empty(), "named {:?}", d.outcome.named);
}
