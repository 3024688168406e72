//! Issue acceptance: the report's best controller on the shipped profiles.

use baselines::controllers::ReportCase;
use baselines::{metrics, rollout};
use env_core::{EffectId, Profile, Scenario};

#[test]
fn best_controller_balances_30s_on_report_rig_within_quarter_metre_after_10s() {
    let p = Profile::report_rig();
    for e in [EffectId::EncoderQuantization, EffectId::AdcQuantization, EffectId::DerivativeFilter, EffectId::SensorNoise] {
        assert!(p.is_on(e), "{} must be on for this check", e.name());
    }
    for seed in 0..4 {
        let mut c = ReportCase::CurrentDeadZone.controller();
        let tr = rollout::run(&p, &Scenario::default(), &mut c, 30.0, seed).unwrap();
        let f = metrics::figures(&tr, 0.5);
        assert!(f.success, "seed {seed}: fell or hit the soft limit: {f:?}");
        assert!(f.max_abs_x_after_10s_m < 0.25, "seed {seed}: cart left +-0.25 m after 10 s: {f:?}");
    }
}

#[test]
fn report_identified_run_is_reported_as_it_comes_out() {
    // The published friction and dead zone together: the report's best
    // controller loses the pendulum. This records that outcome; if the model
    // changes so that it balances, this test says so.
    let p = Profile::builtin("report-identified").unwrap();
    let mut c = ReportCase::CurrentDeadZone.controller();
    let tr = rollout::run(&p, &Scenario::default(), &mut c, 30.0, 0).unwrap();
    let f = metrics::figures(&tr, 0.5);
    println!("report-identified, lqr-current-deadzone: {f:?}");
    assert!(!f.success && f.time_upright_s < 5.0, "{f:?}");
}

#[test]
fn closed_loop_trajectory_converges_in_the_substep() {
    // Halving the substep on the default profile under the report's LQR
    // changes the 5 s response by less than 1 mm and 1 mrad. Noise and
    // quantization are off: with them, a difference far below one encoder
    // pulse flips a reading and the runs part for reasons of sensing, not of
    // integration.
    let mut p = Profile::report_rig();
    for e in [EffectId::SensorNoise, EffectId::EncoderQuantization, EffectId::AdcQuantization] {
        p.set_on(e, false);
    }
    let mut fine = p.clone();
    fine.set("rig.substeps", 10.0).unwrap();
    let run = |p: &Profile| {
        let mut c = ReportCase::CurrentDeadZone.controller();
        rollout::run(p, &Scenario::default(), &mut c, 5.0, 0).unwrap()
    };
    let (a, b) = (run(&p), run(&fine));
    let dx = a.state.iter().zip(&b.state).map(|(u, v)| (u[0] - v[0]).abs()).fold(0.0, f64::max);
    let dth = a.state.iter().zip(&b.state).map(|(u, v)| (u[2] - v[2]).abs()).fold(0.0, f64::max);
    assert!(dx < 1e-3 && dth < 1e-3, "dx {dx} m, dtheta {dth} rad");
}
