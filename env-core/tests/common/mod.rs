//! Helpers shared by the env-core integration tests (one copy, so every
//! test drives the rig with the same controller).

/// The report's rig controller (Table 7, current drive, dead-zone
/// compensated, Appendix Ie map), u = map(-K y) in A.
pub fn report_lqr(y: &[f64; 4]) -> f64 {
    const K: [f64; 4] = [-7.2231, -15.9656, -77.7324, -17.5079];
    let f: f64 = -(0..4).map(|i| K[i] * y[i]).sum::<f64>();
    let u = if f > 1.0 {
        0.482 * f + 2.51
    } else if f < -1.0 {
        0.482 * f - 2.51
    } else {
        0.0
    };
    u.clamp(-12.0, 12.0)
}
