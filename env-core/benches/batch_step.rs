//! Env-steps per second of the batch with every effect of the default
//! profile on, at N = 1, 64, 1024 and 4096 (criterion prints elements/s),
//! with the four-lane path and, as its peer in the same run, without it,
//! and the cost of a reset with and without randomization.

mod common;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use env_core::{Autoreset, Batch, Profile, Scenario, StepOut, TaskBatch};

fn bench_batch(c: &mut Criterion) {
    bench_batch_path(c, "batch_step_report_rig", true);
    // the peer in the same run: every env on the scalar path (`Batch::set_lanes(false)`)
    bench_batch_path(c, "batch_step_report_rig_scalar", false);
}

fn bench_batch_path(c: &mut Criterion, name: &str, lanes: bool) {
    let mut group = c.benchmark_group(name);
    for n in [1usize, 64, 1024, 4096] {
        let mut batch = Batch::new(Profile::report_rig(), Scenario::default(), n, 0).unwrap();
        batch.set_lanes(lanes);
        // A bounded, varying command so friction and dead zone are exercised.
        let commands: Vec<f64> = (0..n).map(|i| ((i % 13) as f64 - 6.0) * 0.8).collect();
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                batch.step(&commands).unwrap();
                // Keep episodes alive: re-centre envs that drifted far.
                if batch.slot(0).steps % 2000 == 0 {
                    batch.reset_all(None).unwrap();
                }
            })
        });
    }
    group.finish();
}

/// One env reset: without randomization it reuses the model compiled at
/// construction; the peer, a one-entry `[randomize]` table, compiles a
/// drawn profile at every reset (what every reset did before).
fn bench_reset(c: &mut Criterion) {
    let mut group = c.benchmark_group("reset_env");
    let mut randomized = Profile::report_rig();
    randomized.set_randomize("rig.cart_mass_kg", 1.3, 1.31).unwrap();
    for (name, p) in [("nominal", Profile::report_rig()), ("randomized", randomized)] {
        let mut batch = Batch::new(p, Scenario::default(), 1, 0).unwrap();
        group.bench_function(name, |b| b.iter(|| batch.reset_env(0, None).unwrap()));
    }
    group.finish();
}

/// The whole env step of the Balance task (actions scaled, physics,
/// measured observer rows, rewards, flags, next-step autoreset): what a
/// vector env's step costs in Rust, against the bare physics above.
fn bench_task_batch(c: &mut Criterion) {
    bench_task_batch_with(c, "task_batch_step_balance", common::balance_spec());
    // the observer that costs most (an EKF a period): where the observers'
    // place in the step (beside the physics or after it) shows most
    let mut estimate = common::balance_spec();
    estimate.observation.kind = env_core::ObsKind::Estimate;
    bench_task_batch_with(c, "task_batch_step_balance_estimate", estimate);
}

fn bench_task_batch_with(c: &mut Criterion, name: &str, spec: env_core::TaskSpec) {
    let p = Profile::report_rig();
    let mut group = c.benchmark_group(name);
    for n in [1usize, 64, 1024, 4096] {
        let mut tb = TaskBatch::new(p.clone(), spec.clone(), n, 0, Autoreset::NextStep).unwrap();
        let actions: Vec<f64> = (0..n).map(|i| ((i % 13) as f64 - 6.0) / 8.0).collect();
        let w = tb.width();
        let (mut obs, mut reward, mut te, mut tr, mut cause) =
            (vec![0f32; n * w], vec![0.0; n], vec![false; n], vec![false; n], vec![0u8; n]);
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| {
                let out = StepOut {
                    obs: &mut obs,
                    reward: &mut reward,
                    terminated: &mut te,
                    truncated: &mut tr,
                    cause: &mut cause,
                    final_obs: None,
                };
                tb.step(&actions, out).unwrap();
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_batch, bench_reset, bench_task_batch);
criterion_main!(benches);
