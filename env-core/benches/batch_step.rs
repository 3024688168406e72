//! Env-steps per second of the batch with every effect of the default
//! profile on, at N = 1, 64, 1024 and 4096 (criterion prints elements/s).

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

criterion_group!(benches, bench_batch);
criterion_main!(benches);
