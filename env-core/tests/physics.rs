//! Closed-form checks of the nonlinear simulator.

use env_core::sim::{reset_env, step_env, EnvSlot};
use env_core::{Actuation, Batch, EffectId, InitialState, Model, Profile, Scenario, State};

fn run_open_loop(p: &Profile, start: [f64; 4], command: f64, seconds: f64) -> Vec<State> {
    let sc = Scenario { initial: InitialState::fixed(start), kicks: vec![] };
    let mut b = Batch::new(p.clone(), sc, 1, 0).unwrap();
    let steps = (seconds / p.rig("control_period_s")).round() as usize;
    let mut out = vec![b.state(0)];
    for _ in 0..steps {
        b.step(&[command]).unwrap();
        out.push(b.state(0));
    }
    out
}

#[test]
fn energy_is_conserved_without_friction() {
    // Current mode with zero current, rotor inertia on: the rotor is part of
    // the kinetic energy (mass_x includes gamma).
    let mut p = Profile::ideal(Actuation::Current);
    p.set_on(EffectId::MotorInertia, true);
    // Keep the rail ends out of reach: an end stop is an inelastic impact.
    p.set("rig.rail_half_length_m", 100.0).unwrap();
    let model = Model::from_profile(&p).unwrap();
    let traj = run_open_loop(&p, [0.0, 0.3, 2.5, -1.0], 0.0, 10.0);
    let e0 = model.body.energy_j(&traj[0]);
    let drift = traj.iter().map(|s| (model.body.energy_j(s) - e0).abs()).fold(0.0, f64::max);
    // Stated tolerance: 1e-6 of the pendulum's m g l (1.18 J) over 10 s.
    assert!(drift < 1e-6 * model.body.mgl_n_m, "energy drift {drift} J");
    assert!(traj.iter().any(|s| (s.theta_rad - 2.5).abs() > 1.0), "pendulum did swing");
}

fn hanging_with_friction() -> Profile {
    let mut p = Profile::report_rig();
    p.actuation = Actuation::Force;
    p
}

#[test]
fn cart_at_rest_sticks_below_breakaway() {
    let p = hanging_with_friction();
    let breakaway = p.value(EffectId::Stiction, "breakaway_n");
    let traj = run_open_loop(&p, [0.1, 0.0, std::f64::consts::PI, 0.0], breakaway - 1.0, 3.0);
    for s in &traj {
        assert_eq!(s.x_m, 0.1, "cart moved under a force below breakaway");
        assert_eq!(s.x_dot_m_s, 0.0);
    }
}

#[test]
fn cart_at_rest_breaks_away_above_breakaway() {
    let p = hanging_with_friction();
    let breakaway = p.value(EffectId::Stiction, "breakaway_n");
    let traj = run_open_loop(&p, [0.1, 0.0, std::f64::consts::PI, 0.0], breakaway + 1.0, 0.5);
    assert!(traj.last().unwrap().x_m > 0.1 + 1e-3, "cart did not move above breakaway");
}

#[test]
fn sliding_cart_comes_to_rest_without_chatter() {
    // Coast from 0.5 m/s with no force: friction stops the cart, which then
    // stays exactly still; its velocity never changes sign.
    let p = hanging_with_friction();
    let traj = run_open_loop(&p, [0.0, 0.5, std::f64::consts::PI, 0.0], 0.0, 3.0);
    assert!(traj.iter().all(|s| s.x_dot_m_s >= 0.0), "velocity reversed");
    let rest = traj.iter().position(|s| s.x_dot_m_s == 0.0).expect("cart stopped");
    let x_rest = traj[rest].x_m;
    assert!(traj[rest..].iter().all(|s| s.x_m == x_rest && s.x_dot_m_s == 0.0));
}

#[test]
fn constant_voltage_reaches_eq44_steady_speed() {
    // Cart alone (Table 5): alpha V - beta v = mu_c F_N1 + eps v.
    let mut p = Profile::report_rig();
    p.actuation = Actuation::Voltage;
    p.set("rig.pendulum_mass_kg", 0.0).unwrap();
    for e in [EffectId::DeadZone, EffectId::Delay, EffectId::SoftLimit] {
        p.set_on(e, false);
    }
    let coulomb = 0.722969905 * 12.78;
    p.set("effects.coulomb.coulomb_n", coulomb).unwrap();
    p.set("effects.stiction.breakaway_n", 0.781 * 12.78).unwrap();
    p.set("rig.rail_half_length_m", 100.0).unwrap();
    let volts = 7.0;
    let traj = run_open_loop(&p, [0.0; 4], volts, 3.0);
    let (kt, r, res, ke, bm) = (0.0592, 0.026, 1.1, 0.0592, 7.64e-5);
    let alpha = kt / (r * res);
    let beta = kt * ke / (r * r * res) + bm / (r * r);
    let eps = 5.1343;
    let v_expected = (alpha * volts - coulomb) / (beta + eps);
    let v = traj.last().unwrap().x_dot_m_s;
    assert!((v - v_expected).abs() < 1e-6, "steady speed {v} vs eq. 44 {v_expected}");
}

#[test]
fn soft_limit_cuts_the_motor() {
    let mut p = Profile::report_rig();
    p.set_on(EffectId::Delay, false);
    let sc = Scenario { initial: InitialState::fixed([0.55, 0.0, std::f64::consts::PI, 0.0]), kicks: vec![] };
    let mut b = Batch::new(p, sc, 1, 0).unwrap();
    b.step(&[12.0]).unwrap();
    assert_eq!(b.slot(0).applied, 0.0);
    assert_eq!(b.state(0).x_m, 0.55, "cut motor cannot break the cart free");
}

#[test]
fn rail_end_stops_the_cart_and_conserves_pendulum_momentum() {
    let p = Profile::ideal(Actuation::Force);
    let model = Model::from_profile(&p).unwrap();
    let sc = Scenario { initial: InitialState::fixed([0.768, 1.0, 0.0, 0.0]), kicks: vec![] };
    let mut b = Batch::new(p, sc, 1, 0).unwrap();
    b.step(&[0.0]).unwrap();
    let s = b.state(0);
    // The stop happens mid-period; after it the swinging pendulum may pull the
    // free cart back by a hair, never past the end.
    assert!(s.x_m <= 0.77 && s.x_m > 0.7699, "x {}", s.x_m);
    assert!(s.x_dot_m_s.abs() < 1e-5, "cart stopped: {}", s.x_dot_m_s);
    // Generalized momentum of the pendulum, m l cos(theta) x' + J theta', was m l before.
    let b_ = model.body;
    let p_theta = b_.ml_kg_m * s.theta_rad.cos() * s.x_dot_m_s + b_.pivot_inertia_kg_m2 * s.theta_dot_rad_s;
    assert!((p_theta - b_.ml_kg_m).abs() < 1e-3 * b_.ml_kg_m, "p_theta {p_theta} vs {}", b_.ml_kg_m);
    assert!(s.theta_dot_rad_s > 0.5, "pendulum swings on: {}", s.theta_dot_rad_s);
}

#[test]
fn halving_the_substep_changes_a_5s_trajectory_little() {
    // Stated tolerance: 1e-4 m and 1e-3 rad over 5 s, 5 against 10 substeps,
    // free swing from 1 rad with stick-slip (1.0 N sliding, 1.2 N breakaway).
    // Breakaway with static above sliding friction is where trajectories are
    // most sensitive; without it the same comparison agrees to ~1e-6 rad.
    let mut p = Profile::report_rig();
    p.actuation = Actuation::Force;
    p.set("effects.coulomb.coulomb_n", 1.0).unwrap();
    p.set("effects.stiction.breakaway_n", 1.2).unwrap();
    let mut fine = p.clone();
    fine.set("rig.substeps", 10.0).unwrap();
    let a = run_open_loop(&p, [0.0, 0.0, 1.0, 0.0], 0.0, 5.0);
    let b = run_open_loop(&fine, [0.0, 0.0, 1.0, 0.0], 0.0, 5.0);
    let dx = a.iter().zip(&b).map(|(u, v)| (u.x_m - v.x_m).abs()).fold(0.0, f64::max);
    let dth = a.iter().zip(&b).map(|(u, v)| (u.theta_rad - v.theta_rad).abs()).fold(0.0, f64::max);
    assert!(dx < 1e-4 && dth < 1e-3, "dx {dx} m, dtheta {dth} rad");
    assert!(a.iter().any(|s| s.x_dot_m_s == 0.0) && a.iter().any(|s| s.x_dot_m_s != 0.0), "stick-slip exercised");
}

#[test]
fn kicks_change_angular_velocity_at_their_time() {
    let p = Profile::ideal(Actuation::Force);
    let sc = Scenario { initial: InitialState::fixed([0.0; 4]), kicks: vec![env_core::Kick { time_s: 0.05, delta_theta_dot_rad_s: 0.7 }] };
    let model = Model::from_profile(&p).unwrap();
    let mut slot = EnvSlot::new(model, 0);
    let mut s = State::default();
    reset_env(&mut slot, &mut s, &p, &sc, Some(1)).unwrap();
    for _ in 0..10 {
        step_env(&mut slot, &mut s, 0.0, &sc);
    }
    assert_eq!(s.theta_dot_rad_s, 0.0);
    step_env(&mut slot, &mut s, 0.0, &sc);
    assert!(s.theta_dot_rad_s > 0.69, "{}", s.theta_dot_rad_s);
}

/// Issue 11: every motor-side term reflects to the cart with k_g^2 / r_m^2.
/// Derived here from the shaft speed omega = k_g x_dot / r_m: rotor kinetic
/// energy J omega^2 / 2 = gamma x_dot^2 / 2; bearing power B omega^2 =
/// c x_dot^2; back-EMF k_e omega drives a current whose force opposes x_dot.
#[test]
fn gear_ratio_reflects_inertia_bearing_and_back_emf_squared() {
    use env_core::actuator::Drive;
    for k_g in [1.0, 2.0, 3.5] {
        let mut p = Profile::report_rig();
        p.actuation = Actuation::Voltage;
        p.set("rig.gear_ratio", k_g).unwrap();
        p.set_on(EffectId::MotorInertia, true);
        p.set_on(EffectId::BackEmf, true);
        let (r_m, k_t, r_ohm) = (p.rig("pulley_radius_m"), p.rig("torque_constant_n_m_per_a"), p.rig("armature_resistance_ohm"));
        let j = p.value(EffectId::MotorInertia, "rotor_inertia_kg_m2");
        let b = p.value(EffectId::Viscous, "bearing_damping_n_m_s_per_rad");
        let k_e = p.value(EffectId::BackEmf, "back_emf_v_s_per_rad");
        let x_dot = 0.7;
        let omega = k_g * x_dot / r_m;
        let gamma = j * omega * omega / (x_dot * x_dot);
        let bearing = b * omega * omega / (x_dot * x_dot);
        // Current from the back-EMF alone, force at the cart through k_t k_g / r_m.
        let emf = (k_e * omega / r_ohm) * k_t * k_g / r_m / x_dot;
        let d = Drive::from_profile(&p);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        assert!(close(d.rotor_mass_kg, gamma), "k_g {k_g}: gamma {} vs {gamma}", d.rotor_mass_kg);
        assert!(close(d.damping_n_s_per_m, bearing + emf), "k_g {k_g}: damping {} vs {}", d.damping_n_s_per_m, bearing + emf);
        p.actuation = Actuation::Current;
        assert!(close(Drive::from_profile(&p).damping_n_s_per_m, bearing), "k_g {k_g}: current-mode damping");
    }
}

/// Issue 11: the amplifier lag converges at second order in the substep
/// (it held the lag's end-of-substep value over the whole substep: first
/// order). Ideal current-mode rig with `amp_lag`, a command switching sign
/// every period, 1 s; errors against 640 substeps fall ~4x per halving.
#[test]
fn the_amplifier_lag_converges_at_second_order() {
    let mut p = Profile::ideal(Actuation::Current);
    p.set_on(EffectId::AmpLag, true);
    let run = |substeps: f64| {
        let mut q = p.clone();
        q.set("rig.substeps", substeps).unwrap();
        let sc = Scenario { initial: InitialState::fixed([0.0, 0.0, 0.2, 0.0]), kicks: vec![] };
        let mut b = Batch::new(q, sc, 1, 0).unwrap();
        for k in 0..200 {
            b.step(&[if k % 2 == 0 { 3.0 } else { -2.0 }]).unwrap();
        }
        b.state(0)
    };
    let reference = run(640.0);
    let err = |n: f64| {
        let s = run(n);
        (s.x_m - reference.x_m).abs() + (s.theta_rad - reference.theta_rad).abs()
    };
    let e: Vec<f64> = [5.0, 10.0, 20.0].iter().map(|n| err(*n)).collect();
    eprintln!("amp lag errors at 5, 10, 20 substeps: {e:?}");
    assert!(e[0] / e[1] > 3.0 && e[1] / e[2] > 3.0, "ratios {} {}", e[0] / e[1], e[1] / e[2]);
}

/// Errors of a 1 s run at 5, 10 and 20 substeps against 640.
fn substep_errors(p: &Profile, start: [f64; 4], command: impl Fn(usize) -> f64) -> Vec<f64> {
    let run = |substeps: f64| {
        let mut q = p.clone();
        q.set("rig.substeps", substeps).unwrap();
        let sc = Scenario { initial: InitialState::fixed(start), kicks: vec![] };
        let mut b = Batch::new(q, sc, 1, 0).unwrap();
        for k in 0..200 {
            b.step(&[command(k)]).unwrap();
        }
        b.state(0)
    };
    let r = run(640.0);
    [5.0, 10.0, 20.0].iter().map(|n| run(*n)).map(|s| (s.x_m - r.x_m).abs() + (s.theta_rad - r.theta_rad).abs()).collect()
}

/// Issue 11: the rail-end stop is located inside the substep (it was
/// applied at the substep's end, and a cart pressed against the end was
/// stopped anew each substep): 1 s of a 25 N push into the end with the
/// pendulum swinging was off by 1.6e-2 at 5 substeps against 640 (first
/// order); located, and held as a fixed pivot while pressed, under 1e-6.
#[test]
fn the_rail_end_stop_is_located_inside_the_substep() {
    let p = Profile::ideal(Actuation::Force);
    let e = substep_errors(&p, [0.6, 0.4, 0.3, 0.0], |_| 25.0);
    eprintln!("rail end errors at 5, 10, 20 substeps: {e:?}");
    assert!(e.iter().all(|v| *v < 1e-6), "{e:?}");
}

/// Issue 11: the soft-limit switch cuts the motor where the cart crosses
/// it inside the substep (it cut at the next substep's start: 5.8e-3 at 5
/// substeps, first order); the cart then coasts into the rail end.
#[test]
fn the_soft_limit_cut_is_located_inside_the_substep() {
    let mut p = Profile::ideal(Actuation::Current);
    p.set_on(EffectId::SoftLimit, true);
    p.set_on(EffectId::Viscous, true);
    let e = substep_errors(&p, [0.35, 0.0, 0.1, 0.0], |_| 6.0);
    eprintln!("soft limit errors at 5, 10, 20 substeps: {e:?}");
    assert!(e.iter().all(|v| *v < 1e-6), "{e:?}");
}

/// `applied` is what reaches the motor at the period's end: 0 wherever the
/// cart ends the period beyond the switch, also when it crossed it inside the
/// last substep (it was the lagged amplifier output there).
#[test]
fn applied_is_zero_whenever_the_period_ends_beyond_the_soft_limit() {
    let p = Profile::report_rig();
    let sc = Scenario { initial: InitialState { low: [0.40, 0.2, 0.0, 0.0], high: [0.45, 1.5, 0.0, 0.0] }, kicks: vec![] };
    let mut b = Batch::new(p, sc, 400, 3).unwrap();
    let u = vec![6.0; b.len()];
    let (mut crossings, mut checked) = (0, 0);
    for _ in 0..60 {
        let before: Vec<f64> = b.x_m.clone();
        b.step(&u).unwrap();
        for i in 0..b.len() {
            let limit = b.slot(i).model.soft_limit_m;
            if b.x_m[i].abs() >= limit {
                checked += 1;
                crossings += usize::from(before[i].abs() < limit);
                assert_eq!(b.slot(i).applied, 0.0, "env {i} ends at x = {} beyond the switch", b.x_m[i]);
            }
        }
    }
    assert!(crossings > 300 && checked > crossings, "{crossings} crossings, {checked} periods beyond");
}

/// `pivot_coulomb`: a dry torque tau_c at the pivot takes energy
/// tau_c (A1 + A2) per half swing from A1 to A2 (angles from hanging), so
/// m g l (cos A2 - cos A1) = tau_c (A1 + A2): the amplitude falls by a fixed
/// step (2 tau_c / m g l for small swings), not by a fixed ratio. The cart is
/// held by stiction (breakaway far above the pendulum's reaction forces).
#[test]
fn pivot_coulomb_torque_takes_the_closed_form_energy_per_half_swing() {
    let mut p = Profile::ideal(Actuation::Force);
    p.set_on(EffectId::PivotCoulomb, true);
    let tau_c = 0.005;
    p.set("effects.pivot_coulomb.pivot_coulomb_n_m", tau_c).unwrap();
    p.set_on(EffectId::Coulomb, true);
    p.set_on(EffectId::Stiction, true);
    p.set("effects.coulomb.coulomb_n", 500.0).unwrap();
    p.set("effects.stiction.breakaway_n", 1000.0).unwrap();
    let pi = std::f64::consts::PI;
    let traj = run_open_loop(&p, [0.0, 0.0, pi - 0.2, 0.0], 0.0, 12.0);
    assert!(traj.iter().all(|s| s.x_m == 0.0), "the cart stays stuck");
    let m = p.rig("pendulum_mass_kg");
    let mgl = m * p.rig("gravity_m_s2") * p.rig("pendulum_length_m") / 2.0;
    // swing extrema: where theta_dot changes sign, the larger |theta - pi| of the two samples
    let amp = |s: &State| (s.theta_rad - pi).abs();
    let extrema: Vec<f64> = traj
        .windows(2)
        .filter(|w| w[0].theta_dot_rad_s * w[1].theta_dot_rad_s < 0.0)
        .map(|w| amp(&w[0]).max(amp(&w[1])))
        .filter(|a| *a > 0.03)
        .collect();
    assert!(extrema.len() >= 10, "{} extrema", extrema.len());
    for w in extrema.windows(2) {
        let (a1, a2) = (w[0], w[1]);
        let lost = mgl * (a2.cos() - a1.cos());
        let predicted = tau_c * (a1 + a2);
        assert!((lost / predicted - 1.0).abs() < 0.03, "half swing {a1} -> {a2}: lost {lost} J, closed form {predicted} J");
    }
    // and the step is constant (dry), not a ratio (viscous): first and last steps agree within 5 %
    let steps: Vec<f64> = extrema.windows(2).map(|w| w[0] - w[1]).collect();
    let (first, last) = (steps[0], steps[steps.len() - 1]);
    assert!((first / last - 1.0).abs() < 0.05, "steps {first} vs {last}");
    // off, or at 0 N m, the pendulum swings on
    p.set_on(EffectId::PivotCoulomb, false);
    let free = run_open_loop(&p, [0.0, 0.0, pi - 0.2, 0.0], 0.0, 12.0);
    assert!(free.iter().map(amp).fold(0.0, f64::max) > 0.199 && amp(free.last().unwrap()) < 0.2001);
}
