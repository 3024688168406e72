//! Step-rate probe: env-steps/s of the Balance task on the default profile,
//! the four-lane path against the scalar path in the same run, interleaved
//! (`cargo run --release -p env-core --example steprate -- N STEPS ROUNDS`).
//! Actions are uniform in [-1, 1], a new draw every step, as in
//! `benches/python_envs.py`: falls, resets and stick-slip throughout.
//! `STEPRATE_OBS=estimate` (or `history`, `state`) steps that observer
//! instead of the measured reading.
#[path = "../benches/common/mod.rs"]
mod common;

use common::balance_spec;
use env_core::{Autoreset, ObsKind, Profile, StepOut, TaskBatch};
use rand::{RngExt, SeedableRng};

fn rate(n: usize, steps: usize, lanes: bool, actions: &[Vec<f64>]) -> f64 {
    let mut spec = balance_spec();
    spec.observation.kind = match std::env::var("STEPRATE_OBS").as_deref() {
        Ok("estimate") => ObsKind::Estimate,
        Ok("history") => ObsKind::History { k: 4 },
        Ok("state") => ObsKind::State,
        _ => ObsKind::Measured,
    };
    let mut tb = TaskBatch::new(Profile::report_rig(), spec, n, 0, Autoreset::NextStep).unwrap();
    tb.set_lanes(lanes);
    let w = tb.width();
    let (mut obs, mut reward, mut te, mut tr, mut cause) = (vec![0f32; n * w], vec![0.0; n], vec![false; n], vec![false; n], vec![0u8; n]);
    let t = std::time::Instant::now();
    for k in 0..steps {
        let out = StepOut { obs: &mut obs, reward: &mut reward, terminated: &mut te, truncated: &mut tr, cause: &mut cause, final_obs: None };
        tb.step(&actions[k % actions.len()], out).unwrap();
    }
    (n * steps) as f64 / t.elapsed().as_secs_f64()
}

fn main() {
    let arg = |i: usize, d: usize| std::env::args().nth(i).map(|s| s.parse().unwrap()).unwrap_or(d);
    let (n, steps, rounds) = (arg(1, 4096), arg(2, 200), arg(3, 3));
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(0);
    let actions: Vec<Vec<f64>> = (0..8).map(|_| (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()).collect();
    let mut best = [0.0f64; 2];
    for _ in 0..rounds {
        // STEPRATE_ONLY=lanes or =scalar runs one path (for callgrind)
        let only = std::env::var("STEPRATE_ONLY").ok();
        for (k, lanes) in [true, false].into_iter().enumerate() {
            if only.as_deref().is_some_and(|o| (o == "lanes") != lanes) {
                continue;
            }
            best[k] = best[k].max(rate(n, steps, lanes, &actions));
        }
    }
    println!("N={n}: lanes {:.2} M/s, scalar {:.2} M/s, ratio {:.2}x (best of {rounds})", best[0] / 1e6, best[1] / 1e6, best[0] / best[1]);
}
