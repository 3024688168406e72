//! Writes the reference engine's logs of issue 36's seed-dependent cases
//! (items 4 and 5), several noise seeds each, with their nominals, for
//! `cartpend-sysid fit` to be run on: `cargo run --release -p sysid
//! --example seed_cases -- DIR` writes `DIR/CASE-sSEED.csv` and
//! `DIR/CASE.toml`.

#[path = "../tests/common/refsim.rs"]
mod refsim;

use std::path::Path;

use env_core::{EffectId, Profile};
use refsim::{mix_log, RigParams};
use sysid::write_csv;

fn main() {
    let dir = std::env::args().nth(1).expect("usage: seed_cases DIR");
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir).unwrap();
    let without = |off: &[EffectId]| {
        let mut p = Profile::report_rig();
        off.iter().for_each(|id| p.set_on(*id, false));
        p
    };
    let cases: Vec<(&str, RigParams, Profile)> = vec![
        // item 5: Coulomb and stiction both missing from the nominal
        ("coulomb-stiction-missing", RigParams::thesis(), without(&[EffectId::Coulomb, EffectId::Stiction])),
        // item 5: Coulomb and a 1 A dead zone both missing
        ("coulomb-dead-zone-missing", RigParams { dead_zone_a: 1.0, ..RigParams::thesis() }, without(&[EffectId::Coulomb, EffectId::DeadZone])),
        // item 4: a Stribeck peak (0.01 m/s) and a breakaway 30 % high
        ("stribeck-breakaway", RigParams { stribeck_velocity_m_s: 0.01, breakaway_n: 1.3 * 5.715, ..RigParams::thesis() }, Profile::report_rig()),
    ];
    for (name, truth, nominal) in cases {
        std::fs::write(dir.join(format!("{name}.toml")), nominal.to_toml_string()).unwrap();
        for seed in 1..=4 {
            write_csv(&dir.join(format!("{name}-s{seed}.csv")), &mix_log(&truth, 30.0, seed)).unwrap();
        }
        println!("{name}: 4 seeds");
    }
}
