//! Beyond the report: integral action and swing-up.

use baselines::controllers::{ForceMap, IntegralLqr, ReportCase};
use baselines::reference::Reference;
use baselines::{metrics, rollout};
use env_core::{Actuation, InitialState, Profile, Scenario};

#[test]
fn integral_lqr_tracks_a_step_in_x_with_no_steady_error() {
    let p = Profile::report_rig();
    let mut c = IntegralLqr::design(
        &p,
        Actuation::Current,
        [55.0, 1.0, 580.0, 1.0, 20.0],
        ForceMap::REPORT_DEAD_ZONE,
        Reference::Step { at_s: 2.0, to_m: 0.15 },
    )
    .unwrap();
    let tr = rollout::run(&p, &Scenario::default(), &mut c, 30.0, 0).unwrap();
    let f = metrics::figures(&tr, 0.5);
    assert!(f.success, "{f:?}");
    // Mean of the last 20 % of the run is at the reference.
    assert!((f.steady_x_m - 0.15).abs() < 0.03, "steady x {} vs 0.15", f.steady_x_m);
}

#[test]
fn integral_lqr_removes_the_offset_plain_lqr_leaves() {
    // With a miscalibrated angle sensor, plain LQR settles off centre; the
    // integral on x brings the cart back.
    let mut p = Profile::report_rig();
    p.set_on(env_core::EffectId::AngleOffset, true);
    p.set("effects.angle_offset.angle_offset_rad", 0.01).unwrap();
    let mut plain = ReportCase::CurrentDeadZone.controller();
    let fp = metrics::figures(&rollout::run(&p, &Scenario::default(), &mut plain, 30.0, 0).unwrap(), 0.5);
    let mut integ = IntegralLqr::design(&p, Actuation::Current, [55.0, 1.0, 580.0, 1.0, 20.0], ForceMap::REPORT_DEAD_ZONE, Reference::Constant { x_m: 0.0 }).unwrap();
    let fi = metrics::figures(&rollout::run(&p, &Scenario::default(), &mut integ, 30.0, 0).unwrap(), 0.5);
    assert!(fi.success, "{fi:?}");
    assert!(fi.steady_x_m.abs() < fp.steady_x_m.abs() || !fp.success, "integral {} vs plain {}", fi.steady_x_m, fp.steady_x_m);
}

/// SwingUp's protocol in Rust for the swing-up named `name` on `p`: 12 starts
/// around hanging (the corners and centre of a +-0.05 box in x and theta, at
/// rest and moving, each with its own noise seed), 15 s each. Per start:
/// (upright within 10 s and never out again and inside the soft limit, up at s).
fn swing_up_protocol(name: &str, p: &Profile) -> Vec<(bool, Option<f64>)> {
    use std::f64::consts::PI;
    let mut starts = vec![];
    for (x0, v0) in [(0.0, 0.0), (0.05, -0.05), (-0.05, 0.05)] {
        for (th0, w0) in [(0.0, 0.0), (0.05, 0.0), (-0.05, 0.05), (0.02, -0.05)] {
            starts.push([x0, v0, PI + th0, w0]);
        }
    }
    let mut report = vec![];
    for (seed, s0) in starts.iter().enumerate() {
        let sc = Scenario { initial: InitialState::fixed(*s0), kicks: vec![] };
        let mut c = baselines::sweep::make_controller(name, p).unwrap();
        let tr = rollout::run(p, &sc, c.as_mut(), 15.0, seed as u64).unwrap();
        let inside = tr.state.iter().all(|s| s[0].abs() < 0.5);
        let up = tr.state.iter().position(|s| env_core::sensors::wrap_angle(s[2]).abs() < 0.5);
        let stays = up.is_some_and(|k| tr.state[k..].iter().all(|s| env_core::sensors::wrap_angle(s[2]).abs() < 0.5));
        let up_s = up.map(|k| tr.t_s[k]);
        report.push((inside && stays && up_s.is_some_and(|t| t <= 10.0), up_s));
    }
    eprintln!("RESULT {name}: {report:?}");
    report
}

/// The bar: 10 of 12 up within 10 s and held inside the soft limit,
/// and no slow creep (the median start up within 8 s).
fn assert_swings_up(report: &[(bool, Option<f64>)]) {
    let ok = report.iter().filter(|r| r.0).count();
    assert!(ok >= 10, "swing-up succeeded {ok}/12: (success, up at s) {report:?}");
    let mut ups: Vec<f64> = report.iter().filter_map(|r| r.1).collect();
    ups.sort_by(f64::total_cmp);
    assert!(ups.len() >= 10 && ups[ups.len() / 2] < 8.0, "{ups:?}");
}

#[test]
fn energy_swing_up_swings_up_within_10_s_and_balances_inside_the_soft_limit() {
    assert_swings_up(&swing_up_protocol("swingup-energy-current", &Profile::report_rig()));
}

#[test]
fn energy_swing_up_on_the_voltage_drive_swings_up_within_10_s() {
    let mut p = Profile::report_rig();
    p.actuation = Actuation::Voltage;
    assert_swings_up(&swing_up_protocol("swingup-energy-voltage", &p));
}

#[test]
fn energy_swing_up_is_named_for_each_drive() {
    use baselines::sweep::swingup_controller_name;
    assert_eq!(swingup_controller_name(Actuation::Current), Some("swingup-energy-current"));
    assert_eq!(swingup_controller_name(Actuation::Voltage), Some("swingup-energy-voltage"));
    for name in ["swingup-energy-current", "swingup-energy-voltage"] {
        assert_eq!(baselines::sweep::make_controller(name, &Profile::report_rig()).unwrap().name(), name);
    }
}

/// rms of x - x_ref over a run, m.
fn track_rms_m(tr: &rollout::Trajectory, r: &Reference) -> f64 {
    let se: f64 = tr.t_s.iter().zip(&tr.state).map(|(t, s)| (s[0] - r.x_m(*t)).powi(2)).sum();
    (se / tr.t_s.len() as f64).sqrt()
}

#[test]
fn track_lqi_follows_the_tracks_sine_far_closer_than_the_balance_weights() {
    // Track's baseline must be a fair opponent: on report-rig it follows the
    // 0.2 m, 8 s sine to a few cm, where the balance-weighted integral LQR
    // lags and overshoots by more than the reference's own rms (0.141 m).
    let r = Reference::Sine { amplitude_m: 0.2, period_s: 8.0 };
    for act in [Actuation::Current, Actuation::Voltage] {
        let mut p = Profile::report_rig();
        p.actuation = act;
        let mut track = baselines::sweep::make_controller(baselines::sweep::track_controller_name(act), &p).unwrap();
        let tr = rollout::run(&p, &Scenario::default(), track.as_mut(), 30.0, 3).unwrap();
        let f = metrics::figures(&tr, 0.5);
        assert!(f.success, "{act:?}: {f:?}");
        let rms_track = track_rms_m(&tr, &r);
        assert!(rms_track < 0.06, "{act:?}: tracking rms {rms_track}");
        if act == Actuation::Current {
            let mut slow = IntegralLqr::design(&p, act, [55.0, 1.0, 580.0, 1.0, 20.0], ForceMap::REPORT_DEAD_ZONE, r).unwrap();
            let rms_slow = track_rms_m(&rollout::run(&p, &Scenario::default(), &mut slow, 30.0, 3).unwrap(), &r);
            assert!(rms_slow > 0.141 && rms_track < rms_slow / 3.0, "track {rms_track} vs balance weights {rms_slow}");
        }
    }
}
