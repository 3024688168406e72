//! Discrete-time LQR: Riccati iteration on the zero-order-hold model.

use nalgebra::{Matrix4, Vector4};

use env_core::linear::LinearModel;

/// Gain `K` (u = -K x) minimizing sum x'Qx + R u^2 for the discrete model.
///
/// Solves the discrete algebraic Riccati equation by the structure-preserving
/// doubling algorithm, which converges quadratically even when the closed
/// loop has a pole close to the unit circle (the slow cart mode here), where
/// plain Riccati iteration stalls short of full precision.
///
/// Returns `None` if it does not converge (an unstabilizable pair).
pub fn dlqr(d: &LinearModel, q_diag: [f64; 4], r: f64) -> Option<[f64; 4]> {
    let q = Matrix4::from_diagonal(&Vector4::from(q_diag));
    let p = dare(&d.a, &d.b, &q, r)?;
    let k = (d.b.transpose() * p * d.a) / (r + (d.b.transpose() * p * d.b)[(0, 0)]);
    Some([k[0], k[1], k[2], k[3]])
}

/// Stabilizing solution P of P = A'PA - A'PB (R + B'PB)^-1 B'PA + Q (SDA).
pub fn dare(a: &Matrix4<f64>, b: &Vector4<f64>, q: &Matrix4<f64>, r: f64) -> Option<Matrix4<f64>> {
    let id = Matrix4::identity();
    let (mut ak, mut gk, mut hk) = (*a, b * b.transpose() / r, *q);
    for _ in 0..100 {
        let w = (id + gk * hk).try_inverse()?;
        let a_next = ak * w * ak;
        let g_next = gk + ak * w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w * ak;
        let done = (h_next - hk).abs().max() <= 1e-15 * h_next.abs().max();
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
