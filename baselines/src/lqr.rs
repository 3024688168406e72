//! Discrete-time LQR on the zero-order-hold model, and the report's designs.

use nalgebra::{DMatrix, DVector, Matrix4};
use serde::Serialize;

use env_core::linear::{eigenvalues, report_force_model, report_voltage_model, zoh, LinearModel};
use env_core::{Actuation, Profile};

/// Gain `K` (u = -K x) minimizing sum x'Qx + R u^2 for the discrete model.
pub fn dlqr(d: &LinearModel, q_diag: [f64; 4], r: f64) -> Option<[f64; 4]> {
    let a = DMatrix::from_column_slice(4, 4, d.a.as_slice());
    let b = DMatrix::from_column_slice(4, 1, d.b.as_slice());
    let k = dlqr_n(&a, &b, &DMatrix::from_diagonal(&DVector::from_row_slice(&q_diag)), r)?;
    Some([k[0], k[1], k[2], k[3]])
}

/// Single-input discrete LQR of any order: K = (R + B'PB)^-1 B'PA, or `None` when
/// the Riccati solver does not converge or its gain does not stabilize the loop.
///
/// The check is not redundant: with weights many decades apart (q = 1e300, r = 1)
/// the doubling algorithm "converges" in floating point to a P whose gain leaves a
/// closed-loop eigenvalue outside the unit circle (1.02; issue 34), and a gain that
/// destabilizes the rig must never come out of a design.
pub fn dlqr_n(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: f64) -> Option<DVector<f64>> {
    let p = dare(a, b, q, r)?;
    let s = r + (b.transpose() * &p * b)[(0, 0)];
    let k = (b.transpose() * &p * a) / s;
    let k = DVector::from_iterator(k.ncols(), k.iter().copied());
    let closed = a - b * k.transpose();
    (k.iter().all(|v| v.is_finite()) && spectral_radius(&closed) < 1.0).then_some(k)
}

/// The largest |eigenvalue| of a square matrix (NaN entries give NaN, which fails `< 1`).
pub fn spectral_radius(m: &DMatrix<f64>) -> f64 {
    if m.iter().any(|v| !v.is_finite()) {
        return f64::NAN;
    }
    m.clone().complex_eigenvalues().iter().map(|c| c.norm()).fold(0.0, f64::max)
}

/// Stabilizing solution P of P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q.
///
/// Uses the structure-preserving doubling algorithm: it converges
/// quadratically even when the closed loop keeps a pole near the unit circle
/// (the slow cart mode here), where plain Riccati iteration stalls before full
/// precision. Returns `None` if it does not converge.
pub fn dare(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: f64) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let (mut ak, mut gk, mut hk) = (a.clone(), b * b.transpose() / r, q.clone());
    for _ in 0..100 {
        let w = (&id + &gk * &hk).try_inverse()?;
        let a_next = &ak * &w * &ak;
        let g_next = &gk + &ak * &w * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w * &ak;
        let done = (&h_next - &hk).abs().max() <= 1e-15 * h_next.abs().max();
        (ak, gk, hk) = (a_next, g_next, h_next);
        if done {
            return Some(hk);
        }
    }
    None
}

/// Closed-loop matrix A - B K.
pub fn closed_loop(d: &LinearModel, k: &[f64; 4]) -> Matrix4<f64> {
    d.a - d.b * nalgebra::RowVector4::from_row_slice(k)
}

/// The report's cart friction in its LQR models (Appendix Ia).
pub const REPORT_DESIGN_B_N_S_PER_M: f64 = 5.13;

/// The linear model the report designs on: eq. 26 (force input; current
/// modes map force to current afterwards) or eq. 28 (voltage input).
pub fn report_design_model(p: &Profile, actuation: Actuation) -> LinearModel {
    match actuation {
        Actuation::Voltage => report_voltage_model(p, REPORT_DESIGN_B_N_S_PER_M),
        Actuation::Current | Actuation::Force => report_force_model(p, REPORT_DESIGN_B_N_S_PER_M),
    }
}

/// A complex number for JSON.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Eig {
    pub re: f64,
    pub im: f64,
}

/// What `cartpend lqr` prints.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LqrDesign {
    pub actuation: String,
    /// Unit of the input the gain produces: N (current modes) or V.
    pub input_unit: String,
    pub q_diag: [f64; 4],
    pub r: f64,
    pub sample_time_s: f64,
    pub k: [f64; 4],
    /// Eigenvalues of the continuous open-loop A.
    pub open_loop_continuous: Vec<Eig>,
    /// Eigenvalues of the discrete open-loop A_d.
    pub open_loop_discrete: Vec<Eig>,
    /// Eigenvalues of A_d - B_d K.
    pub closed_loop_discrete: Vec<Eig>,
}

fn eigs(a: &Matrix4<f64>) -> Vec<Eig> {
    eigenvalues(a).iter().map(|c| Eig { re: c.re, im: c.im }).collect()
}

/// The report's design procedure: model, c2d (ZOH), dlqr.
pub fn design(p: &Profile, actuation: Actuation, q_diag: [f64; 4], r: f64) -> Option<LqrDesign> {
    let ts = p.rig_constants().control_period_s;
    let c = report_design_model(p, actuation);
    let d = zoh(&c, ts);
    let k = dlqr(&d, q_diag, r)?;
    Some(LqrDesign {
        actuation: actuation.as_str().into(),
        input_unit: if actuation == Actuation::Voltage { "V" } else { "N" }.into(),
        q_diag,
        r,
        sample_time_s: ts,
        k,
        open_loop_continuous: eigs(&c.a),
        open_loop_discrete: eigs(&d.a),
        closed_loop_discrete: eigs(&closed_loop(&d, &k)),
    })
}

/// Integral-action design: the ZOH model augmented with xi[k+1] = xi[k] + Ts x[k],
/// so that a constant disturbance or reference leaves no steady error in x.
/// Returns the 5 gains `[k_x, k_xdot, k_theta, k_thetadot, k_xi]`.
pub fn design_integral(p: &Profile, actuation: Actuation, q_diag: [f64; 5], r: f64) -> Option<[f64; 5]> {
    let ts = p.rig_constants().control_period_s;
    let d = zoh(&report_design_model(p, actuation), ts);
    let mut a = DMatrix::<f64>::zeros(5, 5);
    a.view_mut((0, 0), (4, 4)).copy_from(&d.a);
    a[(4, 0)] = ts;
    a[(4, 4)] = 1.0;
    let mut b = DMatrix::<f64>::zeros(5, 1);
    b.view_mut((0, 0), (4, 1)).copy_from(&d.b);
    let k = dlqr_n(&a, &b, &DMatrix::from_diagonal(&DVector::from_row_slice(&q_diag)), r)?;
    Some([k[0], k[1], k[2], k[3], k[4]])
}
