//! The measured observation.

use env_core::{Batch, InitialState, Profile, Scenario};

#[test]
fn encoder_and_adc_quantize_and_velocity_counts_pulses() {
    let mut p = Profile::report_rig();
    p.set_on(env_core::EffectId::SensorNoise, false);
    let q = 0.000327;
    let sc = Scenario { initial: InitialState::fixed([0.01234, 0.3, 0.05, 0.0]), kicks: vec![] };
    let mut b = Batch::new(p, sc, 1, 0).unwrap();
    for _ in 0..20 {
        b.step(&[0.0]).unwrap();
        let o = b.observation(0);
        let counts = o[0] / q;
        assert!((counts - counts.round()).abs() < 1e-6, "x {} not whole pulses", o[0]);
        let vel_pulses = o[1] / (q / 0.005);
        assert!((vel_pulses - vel_pulses.round()).abs() < 1e-6, "x_dot {} not whole pulses per period", o[1]);
        let lsb = 20.0 / 65536.0 * 0.314;
        let codes = o[2] / lsb;
        assert!((codes - codes.round()).abs() < 1e-6, "theta {} not whole ADC codes", o[2]);
    }
}

#[test]
fn filtered_derivative_tracks_a_steady_rotation() {
    // Pendulum on a held cart (large stiction) is not steady; use the ideal
    // model and compare the filtered derivative with the true rate.
    let mut p = Profile::ideal(env_core::Actuation::Force);
    p.set_on(env_core::EffectId::DerivativeFilter, true);
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 0.3, 0.0]), kicks: vec![] };
    let mut b = Batch::new(p, sc, 1, 0).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..60 {
        b.step(&[0.0]).unwrap();
        if k > 20 {
            // filter lag ~ T + Ts/2 = 12.5 ms at rates ~1-3 rad/s in 0.3 s
            let err = (b.observation(0)[3] - b.state(0).theta_dot_rad_s).abs();
            worst = worst.max(err / b.state(0).theta_dot_rad_s.abs().max(0.1));
        }
    }
    assert!(worst < 0.35, "relative error {worst}");
}

/// The filter's own signature (issue 11: the test above also passed with the
/// filter off): with it on, the measured rate is the backward-Euler
/// recursion of s/(T s + 1) on the true angles, y = (T y_prev + d_theta)/(T + Ts),
/// and differs from the plain difference d_theta / Ts; with it off, it is the
/// plain difference.
#[test]
fn derivative_filter_is_the_first_order_lag_and_off_is_the_plain_difference() {
    for on in [true, false] {
        let mut p = Profile::ideal(env_core::Actuation::Force);
        p.set_on(env_core::EffectId::DerivativeFilter, on);
        let t_s = p.value(env_core::EffectId::DerivativeFilter, "derivative_time_constant_s");
        let ts = p.rig("control_period_s");
        let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 0.3, 0.0]), kicks: vec![] };
        let mut b = Batch::new(p, sc, 1, 0).unwrap();
        let (mut prev, mut y, mut apart) = (b.state(0).theta_rad, 0.0, 0.0f64);
        for _ in 0..60 {
            b.step(&[0.0]).unwrap();
            let th = b.state(0).theta_rad;
            let d = th - prev;
            prev = th;
            y = if on { (t_s * y + d) / (t_s + ts) } else { d / ts };
            let measured = b.observation(0)[3];
            assert!((measured - y).abs() <= 1e-9 * y.abs().max(1.0), "filter {on}: {measured} vs {y}");
            apart = apart.max((measured - d / ts).abs());
        }
        assert_eq!(apart > 0.05, on, "filter {on}: largest distance from the plain difference {apart}");
    }
}

#[test]
fn measured_angle_wraps_like_the_potentiometer() {
    let p = Profile::report_rig();
    let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, std::f64::consts::PI + 0.1, 0.0]), kicks: vec![] };
    let b = Batch::new(p, sc, 1, 0).unwrap();
    let th = b.observation(0)[2];
    assert!((th - (-std::f64::consts::PI + 0.1)).abs() < 2e-3, "{th}");
}
