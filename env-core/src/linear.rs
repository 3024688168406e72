//! Linear models: the Jacobian of the nonlinear model, the report's own
//! linear models (eqs. 26 and 28), and their zero-order-hold discretization.

use nalgebra::{Complex, Matrix4, Matrix5, Vector4};

use crate::dynamics::State;
use crate::effects::kinds::*;
use crate::model::Model;
use crate::profile::Profile;

/// `x' = A x + B u` (continuous) or `x[k+1] = A x[k] + B u[k]` (discrete),
/// state `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel {
    pub a: Matrix4<f64>,
    pub b: Vector4<f64>,
}

/// Time derivative of the state under amplifier output `u`, with the smooth
/// forces only (dry friction has no derivative at rest and is left out).
pub fn derivative(model: &Model, s: &[f64; 4], u: f64) -> [f64; 4] {
    let st = State::from_array(*s);
    let (xdd, thdd) = model.sliding_accelerations(&st, u, 0.0);
    [s[1], xdd, s[3], thdd]
}

/// Jacobian of [`derivative`] at `(s0, u0)` by central differences.
pub fn jacobian(model: &Model, s0: &[f64; 4], u0: f64) -> LinearModel {
    let mut a = Matrix4::zeros();
    for j in 0..4 {
        let h = 1e-6 * s0[j].abs().max(1.0);
        let (mut up, mut dn) = (*s0, *s0);
        up[j] += h;
        dn[j] -= h;
        let (fu, fd) = (derivative(model, &up, u0), derivative(model, &dn, u0));
        for i in 0..4 {
            a[(i, j)] = (fu[i] - fd[i]) / (2.0 * h);
        }
    }
    let h = 1e-6 * u0.abs().max(1.0);
    let (fu, fd) = (derivative(model, s0, u0 + h), derivative(model, s0, u0 - h));
    let b = Vector4::from_fn(|i, _| (fu[i] - fd[i]) / (2.0 * h));
    LinearModel { a, b }
}

/// Jacobian about the upright equilibrium with zero input.
pub fn upright_jacobian(model: &Model) -> LinearModel {
    jacobian(model, &[0.0; 4], 0.0)
}

struct Rigid {
    m_cart: f64,
    m: f64,
    l: f64,
    i_p: f64,
    g: f64,
}

impl Rigid {
    fn of(p: &Profile) -> Self {
        let m = p.rig_constants().pendulum_mass_kg;
        let l = p.rig_constants().pendulum_length_m / 2.0;
        Rigid { m_cart: p.rig_constants().cart_mass_kg, m, l, i_p: m * l * l / 3.0, g: p.rig_constants().gravity_m_s2 }
    }
    /// The report's p = 1 - (m l)^2 / ((M + m)(I_p + m l^2)).
    fn p(&self) -> f64 {
        1.0 - (self.m * self.l).powi(2) / ((self.m_cart + self.m) * (self.i_p + self.m * self.l * self.l))
    }
}

/// The report's force-input model, eq. 26, with cart friction `b_n_s_per_m`.
pub fn report_force_model(p: &Profile, b_n_s_per_m: f64) -> LinearModel {
    let r = Rigid::of(p);
    let (mt, ml, j, pp) = (r.m_cart + r.m, r.m * r.l, r.i_p + r.m * r.l * r.l, r.p());
    let b = b_n_s_per_m;
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        0.0, -b / (mt * pp), -ml * ml * r.g / (mt * j * pp), 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, b * ml / (mt * j * pp), ml * r.g / (j * pp), 0.0,
    );
    let bv = Vector4::new(0.0, 1.0 / (mt * pp), 0.0, -ml / (mt * j * pp));
    LinearModel { a, b: bv }
}

/// The report's voltage-input model, eq. 28, exactly as its Appendix Ib
/// computes it (including where it places `p` and `Z`).
pub fn report_voltage_model(p: &Profile, b_n_s_per_m: f64) -> LinearModel {
    let r = Rigid::of(p);
    let (mt, ml, j, pp) = (r.m_cart + r.m, r.m * r.l, r.i_p + r.m * r.l * r.l, r.p());
    let kt = p.rig_constants().torque_constant_n_m_per_a;
    let kg = p.rig_constants().gear_ratio;
    let rm = p.rig_constants().pulley_radius_m;
    let res = p.rig_constants().armature_resistance_ohm;
    // The report's numbers, whether the profile switches the effects on or not.
    let ke = p.values::<BackEmf>().back_emf_v_s_per_rad;
    let bm = p.values::<Viscous>().bearing_damping_n_m_s_per_rad;
    let jr = p.values::<MotorInertia>().rotor_inertia_kg_m2;
    // The report reflects J and B with k_g (the simulator, physically, with
    // k_g^2: `actuator::Drive`); kept as written, this function reproduces
    // the report. The two agree at the rig's k_g = 1.
    let z = 1.0 + jr * kg / (rm * rm * mt * pp);
    let damp = bm * kg / (rm * rm) + kt * ke * kg * kg / (rm * rm * res) + b_n_s_per_m;
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        0.0, -damp / (mt * pp * z), -(ml * ml * r.g) / (mt * j * z), 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, ml * damp / (j * mt * pp * z), ml * r.g / j + ml.powi(3) * r.g / (mt * j * j * z), 0.0,
    );
    let bv = Vector4::new(0.0, kt * kg / (rm * res * mt * pp * z), 0.0, -(ml * kt * kg) / (rm * res * j * mt * pp * z));
    LinearModel { a, b: bv }
}

/// Zero-order-hold discretization over `dt_s`: the exponential of the
/// augmented matrix `[[A, B], [0, 0]] dt` (what MATLAB's `c2d(..., 'zoh')` does).
pub fn zoh(c: &LinearModel, dt_s: f64) -> LinearModel {
    let mut m = Matrix5::zeros();
    m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(c.a * dt_s));
    m.fixed_view_mut::<4, 1>(0, 4).copy_from(&(c.b * dt_s));
    let e = m.exp();
    LinearModel { a: e.fixed_view::<4, 4>(0, 0).into_owned(), b: e.fixed_view::<4, 1>(0, 4).into_owned() }
}

/// Eigenvalues of `a`, sorted by real part (then imaginary part).
pub fn eigenvalues(a: &Matrix4<f64>) -> Vec<Complex<f64>> {
    let mut ev: Vec<Complex<f64>> = a.complex_eigenvalues().iter().copied().collect();
    ev.sort_by(|x, y| x.re.total_cmp(&y.re).then(x.im.total_cmp(&y.im)));
    ev
}
