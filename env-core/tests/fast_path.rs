//! The integrator's fast arithmetic (division-free stage trigonometry,
//! reciprocals in place of divisions) against the reference path (the
//! library's sine and cosine at every stage angle, true divisions): equal to a
//! couple of ulps per call, and to 1e-9 over 10 s of closed loop with
//! stick-slip and kicks, and of a driven swing with every effect on.
//!
//! The closed loop runs with the sensors' quantization off. With it on, the
//! controller sees the state through a one-count grid: between two count
//! changes its command does not react, so a difference of one ulp grows at
//! the upright pendulum's open-loop rate (about 4.3 /s) until it reaches a
//! count, and any change of rounding ends at the sensors' resolution after a
//! few seconds. That is the sensitivity of the rig model itself (the same
//! happens for a change of the order of two additions), not an error of the
//! integrator; the driven swing below checks the quantized sensors where
//! nothing feeds them back.

use env_core::dynamics::{with_reference_path, sin_cos_near};
use env_core::{Batch, EffectId, InitialState, Kick, Profile, Scenario};

mod common;
use common::report_lqr;

#[test]
fn rotation_matches_the_library_to_a_few_ulps() {
    let mut worst: f64 = 0.0;
    for i in 0..2000 {
        let theta0 = -3.2 + 6.4 * (i as f64) / 1999.0;
        let (s0, c0) = theta0.sin_cos();
        // both series: |d| < 0.003 and beyond
        for j in 0..=80 {
            let d = if j <= 40 { -0.05 + 0.1 * (j as f64) / 40.0 } else { -0.003 + 0.006 * ((j - 41) as f64) / 39.0 };
            let (s, c) = sin_cos_near(s0, c0, d, theta0 + d);
            let (rs, rc) = (theta0 + d).sin_cos();
            worst = worst.max((s - rs).abs()).max((c - rc).abs());
        }
    }
    assert!(worst < 1e-15, "largest difference from the library {worst:e}");
}

/// 10 s of the LQR on the full default profile; the true state every period
/// and the number of periods that ended with the cart stuck.
fn closed_loop(seed: u64, theta0: f64) -> (Vec<[f64; 4]>, usize) {
    let sc = Scenario {
        initial: InitialState::fixed([0.02, 0.0, theta0, 0.0]),
        kicks: vec![Kick { time_s: 3.0, delta_theta_dot_rad_s: 0.6 }, Kick { time_s: 6.0, delta_theta_dot_rad_s: -0.6 }],
    };
    let mut p = Profile::report_rig();
    p.set_on(EffectId::EncoderQuantization, false);
    p.set_on(EffectId::AdcQuantization, false);
    let mut b = Batch::new(p, sc, 1, seed).unwrap();
    let (mut out, mut stuck) = (Vec::new(), 0);
    for _ in 0..2000 {
        let u = report_lqr(&b.observation(0));
        b.step(&[u]).unwrap();
        let s = b.state(0).to_array();
        stuck += usize::from(s[1] == 0.0);
        out.push(s);
    }
    (out, stuck)
}

#[test]
fn closed_loop_with_stick_slip_matches_the_reference_path_to_1e_9() {
    for (seed, theta0) in [(1, 0.2), (2, -0.15), (3, 0.05), (4, 0.3)] {
        let (fast, stuck) = closed_loop(seed, theta0);
        let (slow, _) = with_reference_path(|| closed_loop(seed, theta0));
        assert!(stuck > 50, "seed {seed}: the cart stuck in only {stuck} periods: no stick-slip to test");
        let worst = fast.iter().zip(&slow).flat_map(|(a, b)| (0..4).map(move |i| (a[i] - b[i]).abs())).fold(0.0, f64::max);
        assert!(worst < 1e-9, "seed {seed}: largest state difference {worst:e}");
        assert!(fast.iter().all(|s| s[2].abs() < 0.5), "seed {seed}: the LQR fell");
    }
}

#[test]
fn the_reference_switch_changes_the_path() {
    // The comparison above means something only if the two paths differ.
    let (fast, _) = closed_loop(1, 0.2);
    let (slow, _) = with_reference_path(|| closed_loop(1, 0.2));
    assert!(fast != slow, "the fast and the reference paths gave identical bits: the switch does nothing");
}

/// 10 s of a square-wave command (+-2.4 A every 0.7 s, about the breakaway force) from a 2 rad swing on
/// the full default profile, quantized sensors included: the cart sticks
/// and slips at every reversal while the pendulum swings through large
/// angles (stage angle steps beyond 0.05 rad take the library path).
fn driven_swing(seed: u64) -> (Vec<[f64; 4]>, Vec<[f64; 4]>, usize) {
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 2.0, 0.0]), kicks: vec![] };
    let mut b = Batch::new(Profile::report_rig(), sc, 1, seed).unwrap();
    let (mut states, mut readings, mut stuck) = (Vec::new(), Vec::new(), 0);
    for k in 0..2000 {
        let u = if (k / 140) % 2 == 0 { 2.4 } else { -2.4 };
        b.step(&[u]).unwrap();
        let s = b.state(0).to_array();
        stuck += usize::from(s[1] == 0.0);
        states.push(s);
        readings.push(b.observation(0));
    }
    (states, readings, stuck)
}

#[test]
fn driven_swing_with_every_effect_matches_the_reference_path_to_1e_9() {
    for seed in [1, 2] {
        let (fast, fast_read, stuck) = driven_swing(seed);
        let (slow, slow_read, _) = with_reference_path(|| driven_swing(seed));
        assert!(stuck > 20 && stuck < 1800, "seed {seed}: the cart stuck in {stuck} of 2000 periods: no stick-slip");
        let worst = fast.iter().zip(&slow).flat_map(|(a, b)| (0..4).map(move |i| (a[i] - b[i]).abs())).fold(0.0, f64::max);
        assert!(worst < 1e-9, "seed {seed}: largest state difference {worst:e}");
        assert_eq!(fast_read, slow_read, "seed {seed}: a quantized reading changed");
    }
}

/// Each env's periods start from the sine and cosine its last period ended
/// on (`EnvSlot::trig_memory`), so the rotations chain over a whole
/// episode: 200 000 periods (a million substeps, 17 minutes of rig time)
/// of a pendulum swung round and round over a cart driven to and fro. The
/// remembered values stay within a few ulps of the library's for the
/// remembered angle, and a reset forgets them.
#[test]
fn chained_rotations_stay_on_the_library_over_a_long_episode() {
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 2.5, 3.0]), kicks: vec![] };
    let mut b = Batch::new(Profile::report_rig(), sc, 1, 0).unwrap();
    let (mut worst, mut chained): (f64, usize) = (0.0, 0);
    for k in 0..200_000 {
        // a period starts from the memory where it holds the state's angle
        chained += usize::from(b.slot(0).trig_memory.0 == b.state(0).theta_rad);
        b.step(&[if (k / 300) % 2 == 0 { 3.0 } else { -3.0 }]).unwrap();
        let (theta, s, c) = b.slot(0).trig_memory;
        assert_eq!(theta, b.state(0).theta_rad, "the memory is the state's angle");
        let (ls, lc) = theta.sin_cos();
        worst = worst.max((s - ls).abs()).max((c - lc).abs());
    }
    assert!(worst < 1e-13, "chained rotations drifted {worst:e} from the library");
    assert_eq!(chained, 200_000 - 1, "every period but the first starts from the last one's end");
    b.reset_env(0, None).unwrap();
    assert!(b.slot(0).trig_memory.0.is_nan(), "a reset keeps the last episode's memory");
}
