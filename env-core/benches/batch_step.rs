//! Env-steps per second of the batch with every effect of the default
//! profile on, at N = 1, 64, 1024 and 4096 (criterion prints elements/s),
//! and the cost of a reset with and without randomization.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use env_core::{Batch, Profile, Scenario};

fn bench_batch(c: &mut Criterion) {
    let mut group = c.benchmark_group("batch_step_report_rig");
    for n in [1usize, 64, 1024, 4096] {
        let mut batch = Batch::new(Profile::report_rig(), Scenario::default(), n, 0).unwrap();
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

criterion_group!(benches, bench_batch, bench_reset);
criterion_main!(benches);
