//! Step-rate probe: env-steps/s of the default profile on N envs
//! (`cargo run --release -p env-core --example steprate -- N STEPS`).
use env_core::{Batch, Profile, Scenario};
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(4096);
    let steps: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(200);
    let mut b = Batch::new(Profile::report_rig(), Scenario::default(), n, 0).unwrap();
    let u: Vec<f64> = (0..n).map(|i| ((i % 13) as f64 - 6.0) * 0.8).collect();
    let t = std::time::Instant::now();
    for _ in 0..steps { b.step(&u).unwrap(); }
    let dt = t.elapsed().as_secs_f64();
    println!("N={n}: {:.0} env-steps/s ({:.0} ns per env-step)", (n * steps) as f64 / dt, dt / (n * steps) as f64 * 1e9);
}
