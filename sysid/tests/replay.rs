//! Replay: the mode chosen for a log, restart points at rest, and a correct
//! model reproducing its own data to within the sensor noise.

mod common;

use common::refsim::{mix_log, RigParams};
use env_core::{Actuation, Profile};
use sysid::experiment::gap;
use sysid::replay::{rest_starts, ReplayMode, TimeSeries, REST_HALF_WIDTH};
use sysid::synth::{synthesize, truth_profile, Excitation, SynthSpec};

#[test]
fn hanging_runs_free_and_balancing_logs_shoot() {
    let p = Profile::report_rig();
    let truth = truth_profile(&p, &[]).unwrap();
    let hanging = synthesize(&truth, &SynthSpec::open_loop(Excitation::Steps, 10.0, Actuation::Current)).unwrap();
    assert_eq!(ReplayMode::auto(&hanging, 40), ReplayMode::Free);
    let balancing = synthesize(&truth, &SynthSpec::balance(10.0)).unwrap();
    assert_eq!(ReplayMode::auto(&balancing, 40), ReplayMode::Shooting { horizon: 40 });
}

#[test]
fn restarts_are_at_rest() {
    let truth = truth_profile(&Profile::report_rig(), &[]).unwrap();
    let log = synthesize(&truth, &SynthSpec::open_loop(Excitation::Mix, 30.0, Actuation::Current)).unwrap();
    let starts = rest_starts(&log, 1000);
    assert!(starts.len() >= 4, "{starts:?}");
    assert_eq!(starts[0], 0);
    for s in &starts[1..] {
        let w = &log.x_m[s - REST_HALF_WIDTH..=s + REST_HALF_WIDTH];
        assert!(w.iter().all(|x| *x == log.x_m[*s]), "cart moves around restart {s}");
    }
}

#[test]
fn the_true_model_reproduces_its_data_to_the_noise() {
    let truth = truth_profile(&Profile::report_rig(), &[]).unwrap();
    for spec in [SynthSpec::open_loop(Excitation::Mix, 20.0, Actuation::Current), SynthSpec::balance(20.0)] {
        let log = synthesize(&truth, &spec).unwrap();
        let mode = ReplayMode::auto(&log, 40);
        let exp = TimeSeries::new(log, mode, &truth);
        let g = gap(&exp, &truth);
        let x = g.channel("x_m").unwrap();
        let th = g.channel("theta_rad").unwrap();
        eprintln!("{mode:?}: x {x:?} theta {th:?}");
        // Within a few encoder counts and a few times the 0.5 mrad angle noise.
        assert!(x.rms < 5.0 * 0.000327, "x {x:?}");
        assert!(th.rms < 10.0 * 0.0005, "theta {th:?}");
    }
}

#[test]
fn hanging_rest_on_the_seam_reads_as_one_angle_near_pi() {
    // The engine's first samples flip between +3.14 and -3.14.
    let log = mix_log(&RigParams::thesis(), 2.0, 3);
    assert!(log.theta_rad[..50].iter().any(|t| *t > 3.0) && log.theta_rad[..50].iter().any(|t| *t < -3.0), "no seam flips");
    let exp = TimeSeries::new(log, ReplayMode::Free, &Profile::report_rig());
    let s = exp.start0.unwrap();
    assert!(std::f64::consts::PI - s[2].abs() < 0.003, "theta0 {}", s[2]);
    assert!(s[3].abs() < 0.02, "spurious theta_dot0 {} rad/s", s[3]);
    assert_eq!(s[1], 0.0, "cart at rest");
}

