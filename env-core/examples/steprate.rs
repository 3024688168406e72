//! Step-rate probe: env-steps/s of the default profile on N envs, the
//! four-lane path against the scalar path in the same run, interleaved
//! (`cargo run --release -p env-core --example steprate -- N STEPS ROUNDS`).
use env_core::{Batch, Profile, Scenario};

fn rate(b: &mut Batch, u: &[f64], steps: usize) -> f64 {
    let t = std::time::Instant::now();
    for _ in 0..steps {
        b.step(u).unwrap();
    }
    (u.len() * steps) as f64 / t.elapsed().as_secs_f64()
}

fn main() {
    let arg = |i: usize, d: usize| std::env::args().nth(i).map(|s| s.parse().unwrap()).unwrap_or(d);
    let (n, steps, rounds) = (arg(1, 4096), arg(2, 200), arg(3, 3));
    let u: Vec<f64> = (0..n).map(|i| ((i % 13) as f64 - 6.0) * 0.8).collect();
    let mut best = [0.0f64; 2];
    for _ in 0..rounds {
        for (k, lanes) in [true, false].into_iter().enumerate() {
            let mut b = Batch::new(Profile::report_rig(), Scenario::default(), n, 0).unwrap();
            b.set_lanes(lanes);
            best[k] = best[k].max(rate(&mut b, &u, steps));
        }
    }
    println!("N={n}: lanes {:.2} M/s, scalar {:.2} M/s, ratio {:.2}x (best of {rounds})", best[0] / 1e6, best[1] / 1e6, best[0] / best[1]);
}
