//! The report's linear models and the Jacobian of the nonlinear model.

use env_core::linear::{eigenvalues, report_force_model, report_voltage_model, upright_jacobian, zoh};
use env_core::{Actuation, Model, Profile};

fn real_eigs(a: &nalgebra::Matrix4<f64>) -> Vec<f64> {
    eigenvalues(a).iter().map(|c| {
        assert!(c.im.abs() < 1e-9, "complex eigenvalue {c}");
        c.re
    }).collect()
}

fn assert_4dp(got: &[f64], want: &[f64]) {
    let mut g = got.to_vec();
    let mut w = want.to_vec();
    g.sort_by(f64::total_cmp);
    w.sort_by(f64::total_cmp);
    for (a, b) in g.iter().zip(&w) {
        assert!((a - b).abs() < 5e-5, "eigenvalues {g:?} vs report {w:?}");
    }
}

#[test]
fn eq26_open_loop_eigenvalues_b5() {
    let p = Profile::report_rig();
    let lin = report_force_model(&p, 5.0);
    assert_4dp(&real_eigs(&lin.a), &[0.0, -5.0943, -2.8305, 4.2817]);
}

#[test]
fn eq26_open_loop_eigenvalues_b513() {
    let lin = report_force_model(&Profile::report_rig(), 5.13);
    assert_4dp(&real_eigs(&lin.a), &[0.0, -5.1354, -2.8821, 4.2797]);
}

#[test]
fn eq28_open_loop_eigenvalues() {
    let lin = report_voltage_model(&Profile::report_rig(), 5.13);
    assert_4dp(&real_eigs(&lin.a), &[0.0, 4.2136, -7.4097, -3.7944]);
}

#[test]
fn jacobian_of_nonlinear_model_matches_eq26() {
    let mut p = Profile::ideal(Actuation::Force);
    p.set_on(env_core::EffectId::Viscous, true);
    p.set("effects.viscous.rail_viscous_n_s_per_m", 5.13).unwrap();
    let model = Model::from_profile(&p).unwrap();
    let j = upright_jacobian(&model);
    let r = report_force_model(&p, 5.13);
    for i in 0..4 {
        for k in 0..4 {
            let (a, b) = (j.a[(i, k)], r.a[(i, k)]);
            assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-12) || (a == 0.0 && b == 0.0) || (a - b).abs() < 1e-9,
                "A[{i},{k}]: jacobian {a} vs eq. 26 {b}");
        }
        let (a, b) = (j.b[i], r.b[i]);
        assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-12) || (a - b).abs() < 1e-9, "B[{i}]: {a} vs {b}");
    }
}

#[test]
fn voltage_jacobian_eigenvalues_are_those_of_the_exact_voltage_model() {
    // The nonlinear voltage model carries gamma as mass exactly; its Jacobian
    // must equal the closed form obtained by adding gamma to the cart mass and
    // beta to the viscous term of eq. 26 (scaled by alpha). This checks the
    // numerical linearization against an independent derivation.
    let mut p = Profile::ideal(Actuation::Voltage);
    for e in ["viscous", "motor_inertia", "back_emf"] {
        p.set_on(env_core::EffectId::from_name(e).unwrap(), true);
    }
    let model = Model::from_profile(&p).unwrap();
    let j = upright_jacobian(&model);
    let gamma = 3.5e-5 / (0.026f64 * 0.026);
    let beta = 0.0592 * 0.0592 / (0.026f64 * 0.026 * 1.1) + 7.64e-5 / (0.026f64 * 0.026);
    let alpha = 0.0592 / (0.026 * 1.1);
    let mut q = p.clone();
    q.set("rig.cart_mass_kg", 1.3032 + gamma).unwrap();
    let f = report_force_model(&q, 5.1343 + beta);
    for i in 0..4 {
        for k in 0..4 {
            assert!((j.a[(i, k)] - f.a[(i, k)]).abs() < 1e-6 * f.a[(i, k)].abs().max(1.0), "A[{i},{k}]");
        }
        assert!((j.b[i] - alpha * f.b[i]).abs() < 1e-6 * f.b[i].abs().max(1.0), "B[{i}]");
    }
}

#[test]
fn zoh_discretization_maps_eigenvalues_through_exp() {
    let c = report_force_model(&Profile::report_rig(), 5.13);
    let d = zoh(&c, 0.005);
    let mut want: Vec<f64> = real_eigs(&c.a).iter().map(|l| (l * 0.005).exp()).collect();
    let mut got = real_eigs(&d.a);
    want.sort_by(f64::total_cmp);
    got.sort_by(f64::total_cmp);
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-10, "{got:?} vs {want:?}");
    }
    // B_d = integral_0^T e^{As} ds B: compare with a fine trapezoid sum.
    let n = 2000;
    let mut acc = nalgebra::Vector4::zeros();
    for i in 0..=n {
        let s = 0.005 * i as f64 / n as f64;
        let w = if i == 0 || i == n { 0.5 } else { 1.0 };
        acc += (c.a * s).exp() * c.b * w * (0.005 / n as f64);
    }
    assert!((acc - d.b).norm() < 1e-9 * d.b.norm().max(1e-3), "{acc} vs {}", d.b);
}
