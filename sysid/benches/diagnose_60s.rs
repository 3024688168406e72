//! Diagnosis time of a 60 s log at 200 Hz (issue 6: within 30 s on the
//! 2-core machine): an open-loop log with hidden Coulomb friction (free-run
//! replay) and a balancing log with it (shooting replay).

use criterion::{criterion_group, criterion_main, Criterion};
use env_core::{EffectId, Profile};
use sysid::Options;
use sysid::{synthesize, truth_profile, Excitation, Hidden, SynthSpec};
use sysid::diagnose;

fn bench(c: &mut Criterion) {
    let mut nominal = Profile::report_rig();
    nominal.set_on(EffectId::Coulomb, false);
    let truth = truth_profile(&nominal, &[Hidden::parse("coulomb=coulomb_n=5.29").unwrap()]).unwrap();
    let mut group = c.benchmark_group("diagnose_60s_200hz");
    group.sample_size(10);
    for (name, spec) in [
        ("open_loop_free_run", SynthSpec::open_loop(Excitation::Mix, 60.0, nominal.actuation)),
        ("balancing_shooting", SynthSpec::balance(60.0)),
    ] {
        let log = synthesize(&truth, &spec).unwrap();
        assert_eq!(log.len(), 12000);
        group.bench_function(name, |b| {
            b.iter(|| {
                let d = diagnose(log.clone(), &nominal, None, &Options::default());
                assert_eq!(d.outcome.named[0].name, "coulomb");
                d.gap_after.total()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
