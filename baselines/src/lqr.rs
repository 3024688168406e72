//! Discrete-time LQR: Riccati iteration on the zero-order-hold model.

use nalgebra::{Matrix4, Vector4};

use env_core::linear::LinearModel;

/// Gain `K` (u = -K x) minimizing sum x'Qx + R u^2 for the discrete model,
/// by iterating the discrete algebraic Riccati equation to a fixed point.
///
/// Returns `None` if the iteration does not converge (an unstabilizable pair).
pub fn dlqr(d: &LinearModel, q_diag: [f64; 4], r: f64) -> Option<[f64; 4]> {
    let q = Matrix4::from_diagonal(&Vector4::from(q_diag));
    let (a, b) = (d.a, d.b);
    let mut p = q;
    for _ in 0..200_000 {
        let bp = b.transpose() * p;
        let s = r + (bp * b)[(0, 0)];
        let k = (bp * a) / s;
        let next = a.transpose() * p * a - a.transpose() * p * b * k + q;
        let delta = (next - p).abs().max() / next.abs().max().max(1.0);
        p = next;
        if delta < 1e-14 {
            let k = (b.transpose() * p * a) / (r + (b.transpose() * p * b)[(0, 0)]);
            return Some([k[0], k[1], k[2], k[3]]);
        }
    }
    None
}

/// Closed-loop matrix A - B K.
pub fn closed_loop(d: &LinearModel, k: &[f64; 4]) -> Matrix4<f64> {
    d.a - d.b * nalgebra::RowVector4::from_row_slice(k)
}
