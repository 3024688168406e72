//! `deploy --track-sine`: the report's LQR balancing about a cart set-point
//! that moves as a sine, run against the virtual rig in virtual time. The
//! cart moves with the set-point and the pendulum swings several times faster
//! than balancing about a fixed point, which is what the log is for (pivot
//! damping shows in `cartpend sysid` only then: `sysid/tests/closed_loop_tracking.rs`).

mod common;

use std::sync::atomic::AtomicBool;

use common::*;
use rig::{HostConfig, StopReason};
use rig::flags;
use rig::{Policy, Tracking};
use rig::SimSpec;

/// RMS of `f` over the cycles of the run's last `skip_s`-trimmed part.
fn rms_over(o: &SimOutcome, skip_s: f64, f: impl Fn(&rig::Record) -> f64) -> f64 {
    let v: Vec<f64> = o.log.records.iter().filter(|r| r.has(flags::CYCLE) && r.t_s >= skip_s).map(f).collect();
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

#[test]
fn the_lqr_balances_about_a_cart_sine_and_the_pendulum_swings_faster_than_about_a_fixed_point() {
    let seconds = 12.0;
    let mut tracking = Tracking::new(lqr(), "--track-sine", 0.15, 1.5).unwrap();
    let reference = tracking.reference;
    let o = run_sim(&SimSpec::new(), &mut tracking, &HostConfig::new(seconds), &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    // After the ramp-in (the first period) and one more. The cart lags
    // the 1.5 s sine (a fast set-point for the upright pendulum: the LQR
    // trades cart error for angle), so it is not followed closely; what
    // the log is for is that the cart moves about as far and the pendulum
    // swings several times faster than about a fixed point.
    let x_ref_rms = 0.15 / 2f64.sqrt();
    let x_rms = rms_over(&o, 3.0, |r| r.obs[0]);
    let swing = rms_over(&o, 3.0, |r| r.obs[3]);
    let mut fixed = lqr();
    let still = run_sim(&SimSpec::new(), fixed.as_mut(), &HostConfig::new(seconds), &AtomicBool::new(false));
    let swing_still = rms_over(&still, 3.0, |r| r.obs[3]);
    let x_max = o.log.records.iter().map(|r| r.obs[0].abs()).fold(0.0, f64::max);
    let x_error = rms_over(&o, 3.0, |r| r.obs[0] - reference.at(r.t_s));
    println!("tracking 0.15 m / 1.5 s: x rms {x_rms:.3} m (reference {x_ref_rms:.3}), max |x| {x_max:.3} m, x error rms {x_error:.3} m; theta_dot rms {swing:.3} rad/s, about a fixed point {swing_still:.3}");
    assert!(x_rms > 0.5 * x_ref_rms && x_rms < 3.0 * x_ref_rms && x_max < 0.45, "x rms {x_rms} m, max {x_max} m");
    assert!(swing > 0.3 && swing > 5.0 * swing_still, "theta_dot rms {swing} rad/s tracking, {swing_still} about a fixed point");
    assert!(tracking.name().contains("tracking 0.15 m every 1.5 s"), "{}", tracking.name());
}

#[test]
fn the_inner_policy_sees_the_cart_error_against_the_reference_at_the_loops_time() {
    let tracking = Tracking::new(lqr(), "--track-sine", 0.2, 2.0).unwrap();
    // Past the ramp-in, a quarter period on: x_ref = 0.2 m at rest.
    let e = tracking.error_at(&[0.25, 0.1, 0.01, -0.02], 2.5);
    assert!((e[0] - 0.05).abs() < 1e-12 && (e[1] - 0.1).abs() < 1e-12 && e[2] == 0.01 && e[3] == -0.02, "{e:?}");
    // At the start the set-point stands still at 0: no jump in its speed.
    let e = tracking.error_at(&[0.0, 0.0, 0.0, 0.0], 0.0);
    assert!(e[0] == 0.0 && e[1] == 0.0, "{e:?}");
    // Inside the ramp, the rate is the derivative of the ramped sine (central difference).
    let (h, t) = (1e-6, 0.7);
    let d = (tracking.set_point_at(t + h).0 - tracking.set_point_at(t - h).0) / (2.0 * h);
    assert!((d - tracking.set_point_at(t).1).abs() < 1e-6, "{d} vs {:?}", tracking.set_point_at(t));
}
