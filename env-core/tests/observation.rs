//! Observers: history bookkeeping, the Kalman estimate against the true
//! state, and the batch's measured/state rows unchanged.

use std::f64::consts::PI;

use env_core::observation::{Layout, ObsKind, Observer};
use env_core::sensors::wrap_angle;
use env_core::{InitialState, Kick, Model, Profile, Scenario};

mod common;
use common::{report_lqr, Observed};

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

struct Errors {
    measured: [f64; 2],
    estimate: [f64; 2],
    max_theta: f64,
}

/// 10 s of the report's LQR on the full default profile with two kicks,
/// acting on the measured reading; returns rms velocity errors of the
/// measured reading and of the estimate against the true state.
fn lqr_run(seed: u64) -> Errors {
    let p = Profile::report_rig();
    let sc = Scenario {
        initial: InitialState::fixed([0.0, 0.0, 0.15, 0.0]),
        kicks: vec![Kick { time_s: 3.0, delta_theta_dot_rad_s: 0.6 }, Kick { time_s: 6.0, delta_theta_dot_rad_s: -0.6 }],
    };
    let mut b = Observed::new(p, sc, 1, seed, ObsKind::Estimate, Layout::Raw);
    let (mut em, mut ee) = ([Vec::new(), Vec::new()], [Vec::new(), Vec::new()]);
    let mut max_theta: f64 = 0.0;
    for _ in 0..2000 {
        let u = report_lqr(&b.reading(0));
        b.step(&[u]);
        let (s, m, e) = (b.state(0).to_array(), b.reading(0), b.observer(0).current());
        for (k, idx) in [1usize, 3].iter().enumerate() {
            em[k].push(m[*idx] - s[*idx]);
            ee[k].push(e[*idx] - s[*idx]);
        }
        max_theta = max_theta.max(s[2].abs());
    }
    Errors { measured: [rms(&em[0]), rms(&em[1])], estimate: [rms(&ee[0]), rms(&ee[1])], max_theta }
}

#[test]
fn estimate_beats_the_measured_velocities_under_lqr_with_kicks() {
    for seed in [1, 2] {
        let e = lqr_run(seed);
        assert!(e.max_theta < 0.5, "the LQR fell: max |theta| {}", e.max_theta);
        let fx = e.measured[0] / e.estimate[0];
        let fth = e.measured[1] / e.estimate[1];
        println!(
            "seed {seed}: x_dot rms measured {:.4} estimate {:.4} m/s (x{fx:.2}); theta_dot rms measured {:.4} estimate {:.4} rad/s (x{fth:.2})",
            e.measured[0], e.estimate[0], e.measured[1], e.estimate[1]
        );
        assert!(fx > 3.0, "x_dot: estimate only {fx:.2}x better than the measured reading");
        assert!(fth > 3.0, "theta_dot: estimate only {fth:.2}x better than the measured reading");
    }
}

#[test]
fn estimate_holds_across_the_seam_in_a_spin() {
    // Released over the top at 9 rad/s with no command: the pendulum spins
    // round and round, crossing the potentiometer's +-pi seam each turn.
    let p = Profile::report_rig();
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 0.3, 9.0]), kicks: vec![] };
    let mut b = Observed::new(p, sc, 1, 3, ObsKind::Estimate, Layout::Trig);
    let (mut crossings, mut worst_th, mut worst_w) = (0, 0.0f64, 0.0f64);
    let mut prev = b.state(0).theta_rad;
    for k in 0..600 {
        b.step(&[0.0]);
        let s = b.state(0);
        if wrap_angle(s.theta_rad).signum() != wrap_angle(prev).signum() && wrap_angle(s.theta_rad).abs() > 1.0 {
            crossings += 1;
        }
        prev = s.theta_rad;
        let e = b.observer(0).current();
        assert!(e[2] > -PI && e[2] <= PI, "estimate theta {} outside (-pi, pi]", e[2]);
        if k >= 20 {
            worst_th = worst_th.max(wrap_angle(e[2] - s.theta_rad).abs());
            worst_w = worst_w.max((e[3] - s.theta_dot_rad_s).abs());
        }
        // The trig row is continuous through the seam.
        let mut row = [0f32; 5];
        b.observer(0).write(&mut row);
        assert!((row[2] as f64 - e[2].cos()).abs() < 1e-6 && (row[3] as f64 - e[2].sin()).abs() < 1e-6);
    }
    assert!(crossings >= 3, "only {crossings} seam crossings: not a spin");
    assert!(worst_th < 0.02, "angle error up to {worst_th} rad across the seam");
    assert!(worst_w < 0.5, "angular velocity error up to {worst_w} rad/s across the seam");
}

#[test]
fn history_is_exactly_the_shifted_readings_and_commands() {
    let model = Model::from_profile(&Profile::report_rig()).unwrap();
    let k = 3;
    let mut o = Observer::new(ObsKind::History { k }, Layout::Raw, &model, 12.0).unwrap();
    assert_eq!(o.width(), 3 * 4 + 3);
    assert_eq!(o.bounds()[..5], [1.0, 10.0, PI, 50.0, 1.0]);
    assert_eq!(o.bounds()[12..], [1.0, 1.0, 1.0]);
    let r = |i: usize| [0.01 * i as f64, 0.1 * i as f64, -0.02 * i as f64, 0.5 * i as f64];
    o.reset(&r(0));
    let mut row = vec![0f32; o.width()];
    o.write(&mut row);
    // Before k periods: the reset reading repeated, zero commands.
    let expect0: Vec<f32> = (0..3).flat_map(|_| r(0).map(|v| v as f32)).chain([0.0; 3]).collect();
    assert_eq!(row, expect0);
    let commands = [6.0, -3.0, 24.0, 1.2];
    for (i, c) in commands.iter().enumerate() {
        o.update(&r(i + 1), *c);
    }
    o.write(&mut row);
    let mut expect: Vec<f32> = [4, 3, 2].iter().flat_map(|&i| r(i).map(|v| v as f32)).collect();
    // newest first, normalized by 12 A, 24 A clipped to 1
    expect.extend([0.1f32, 1.0, -0.25]);
    assert_eq!(row, expect);

    // Trig layout: each reading as x, x_dot, cos, sin, theta_dot.
    let mut t = Observer::new(ObsKind::History { k: 2 }, Layout::Trig, &model, 12.0).unwrap();
    t.reset(&r(0));
    t.update(&r(1), 12.0);
    let mut row = vec![0f32; t.width()];
    assert_eq!(row.len(), 2 * 5 + 2);
    t.write(&mut row);
    let tr = |a: [f64; 4]| [a[0] as f32, a[1] as f32, a[2].cos() as f32, a[2].sin() as f32, a[3] as f32];
    let expect: Vec<f32> = tr(r(1)).into_iter().chain(tr(r(0))).chain([1.0, 0.0]).collect();
    assert_eq!(row, expect);
}

#[test]
fn history_in_a_batch_follows_the_measured_readings() {
    let p = Profile::report_rig();
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 0.1, 0.0]), kicks: vec![] };
    let mut b = Observed::new(p, sc, 2, 7, ObsKind::History { k: 2 }, Layout::Raw);
    let mut prev = b.reading(1);
    for step in 0..5 {
        let cmd = [1.5 * step as f64, 30.0];
        b.step(&cmd);
        let mut row = [0f32; 10];
        b.observer(1).write(&mut row);
        let now = b.reading(1);
        assert_eq!(row[..4], now.map(|v| v as f32));
        assert_eq!(row[4..8], prev.map(|v| v as f32));
        // command sent now (30 A, clipped to the 12 A limit), then the one before (zero before the first).
        assert_eq!(row[8], 1.0);
        assert_eq!(row[9], if step == 0 { 0.0 } else { 1.0 });
        prev = now;
    }
}

#[test]
fn measured_and_state_rows_are_the_readings_clipped() {
    let p = Profile::report_rig();
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 0.1, 0.0]), kicks: vec![] };
    let mut m = Observed::new(p.clone(), sc.clone(), 1, 5, ObsKind::Measured, Layout::Raw);
    let mut s = Observed::new(p, sc, 1, 5, ObsKind::State, Layout::Trig);
    for _ in 0..20 {
        m.step(&[3.0]);
        s.step(&[3.0]);
        let (mut rm, mut rs) = ([0f32; 4], [0f32; 5]);
        m.observer(0).write(&mut rm);
        s.observer(0).write(&mut rs);
        assert_eq!(rm, m.reading(0).map(|v| v as f32));
        let st = s.state(0);
        assert_eq!(rs, [st.x_m as f32, st.x_dot_m_s as f32, st.theta_rad.cos() as f32, st.theta_rad.sin() as f32, st.theta_dot_rad_s as f32]);
    }
    // A kick between steps shows in a true-state row at once.
    s.tb.kick(0, 1.0).unwrap();
    assert_eq!(s.observer(0).current()[3], s.state(0).theta_dot_rad_s);
}

#[test]
fn bad_observer_arguments_name_the_field() {
    let model = Model::from_profile(&Profile::report_rig()).unwrap();
    let e = Observer::new(ObsKind::History { k: 0 }, Layout::Raw, &model, 12.0).unwrap_err();
    assert_eq!(e.field, "history_length");
    assert!(e.message.contains("[1, 1000]"), "{}", e.message);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let e = Observer::new(ObsKind::Measured, Layout::Raw, &model, bad).unwrap_err();
        assert_eq!(e.field, "command_limit");
    }
    assert_eq!(ObsKind::parse("pixels", 4).unwrap_err().field, "observation");
    assert_eq!(ObsKind::parse("history", 0).unwrap_err().field, "history_length");
    assert_eq!(ObsKind::parse("history", 4).unwrap(), ObsKind::History { k: 4 });
    assert_eq!(Layout::parse("polar").unwrap_err().field, "layout");
    let o = Observer::new(ObsKind::Measured, Layout::Raw, &model, 12.0).unwrap();
    assert_eq!(o.clone().with_reading_bounds(&[1.0]).unwrap_err().field, "obs_bound");
    assert_eq!(o.with_reading_bounds(&[1.0, 1.0, -1.0, 1.0]).unwrap_err().field, "obs_bound[2]");
}

#[test]
fn estimate_survives_non_finite_readings() {
    let model = Model::from_profile(&Profile::report_rig()).unwrap();
    let mut o = Observer::new(ObsKind::Estimate, Layout::Raw, &model, 12.0).unwrap();
    o.reset(&[0.0, 0.0, 0.1, 0.0]);
    o.update(&[f64::NAN, 0.0, f64::INFINITY, 0.0], 1.0);
    assert!(o.current().iter().all(|v| v.is_finite()));
    o.update(&[0.0, 0.0, 0.1, 0.0], f64::NAN);
    assert!(o.current().iter().all(|v| v.is_finite()));
}

/// Issue 11: a true angle past pi reads wrapped in a raw state row (3.22 rad
/// is 3.22 - 2 pi), not clipped at the bound pi.
#[test]
fn a_raw_state_row_wraps_the_angle() {
    let model = Model::from_profile(&Profile::report_rig()).unwrap();
    for (theta, want) in [(3.22, 3.22 - 2.0 * std::f64::consts::PI), (-7.0, -7.0 + 2.0 * std::f64::consts::PI), (1.0, 1.0)] {
        let mut o = Observer::new(ObsKind::State, Layout::Raw, &model, 12.0).unwrap();
        o.reset(&[0.1, 0.0, theta, 2.0]);
        let mut row = [0f32; 4];
        o.write(&mut row);
        assert_eq!(row, [0.1, 0.0, want as f32, 2.0], "theta {theta}");
    }
}
