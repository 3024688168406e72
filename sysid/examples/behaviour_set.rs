//! Writes the fixed set of logs and nominal profiles that a change meant
//! to keep sysid's behaviour is checked on (`scripts/behaviour-set.sh`
//! fits each with two binaries and compares `summary.json` and
//! `report.md` byte for byte, the diagnosis time masked).
//!
//! The set: open loop and closed loop, both drives, a designed experiment,
//! logs of the independent reference engine (`tests/common/refsim.rs`) and
//! of the simulator. Usage: `cargo run --release -p sysid --example
//! behaviour_set -- DIR`; it writes `DIR/NAME.csv` and `DIR/NAME.toml`
//! (the nominal) per case.

#[path = "../tests/common/refsim.rs"]
mod refsim;

use std::path::Path;

use env_core::{Actuation, EffectId, Profile};
use refsim::{balance_log, balance_log_tracking, default_taps, mix_log, run_open_loop, RigParams, SineReference};
use sysid::{write_csv, Log};
use sysid::{synthesize, truth_profile, Excitation, Hidden, SynthSpec};

fn nominal(actuation: Actuation, off: &[EffectId]) -> Profile {
    let mut p = Profile::report_rig();
    p.actuation = actuation;
    for id in off {
        p.set_on(*id, false);
    }
    p
}

fn synth(nominal: &Profile, hidden: &[&str], spec: &SynthSpec) -> Log {
    let hidden: Vec<Hidden> = hidden.iter().map(|h| Hidden::parse(h).unwrap()).collect();
    synthesize(&truth_profile(nominal, &hidden).unwrap(), spec).unwrap()
}

fn main() {
    let dir = std::env::args().nth(1).expect("usage: behaviour_set DIR");
    let dir = Path::new(&dir);
    std::fs::create_dir_all(dir).unwrap();
    let cur = Actuation::Current;
    let volt = Actuation::Voltage;
    let mut cases: Vec<(&str, Log, Profile)> = Vec::new();
    // The simulator's own logs.
    let n = nominal(cur, &[EffectId::Coulomb]);
    cases.push(("sim-open-coulomb", synth(&n, &["coulomb=coulomb_n=5.29"], &SynthSpec::open_loop(Excitation::Mix, 30.0, cur)), n));
    let n = nominal(cur, &[EffectId::DeadZone]);
    cases.push(("sim-closed-dead-zone", synth(&n, &["dead_zone=dead_zone_current_a=0.5"], &SynthSpec::balance(30.0)), n));
    let n = nominal(volt, &[EffectId::BackEmf]);
    cases.push(("sim-voltage-back-emf", synth(&n, &["back_emf"], &SynthSpec::open_loop(Excitation::Mix, 20.0, volt)), n));
    let n = nominal(cur, &[EffectId::Coulomb, EffectId::Delay]);
    cases.push(("sim-open-two", synth(&n, &["coulomb=coulomb_n=5.29", "delay=command_delay_samples=2"], &SynthSpec::open_loop(Excitation::Mix, 30.0, cur)), n));
    // The reference engine's: open loop.
    let mut t = RigParams::thesis();
    t.coulomb_n *= 1.5;
    t.breakaway_n *= 1.5;
    cases.push(("ref-open-friction-high", mix_log(&t, 30.0, 1), Profile::report_rig()));
    let t = RigParams { dead_zone_a: 1.0, ..RigParams::thesis() };
    cases.push(("ref-open-coulomb-dead-zone", mix_log(&t, 30.0, 21), nominal(cur, &[EffectId::Coulomb, EffectId::DeadZone])));
    cases.push(("ref-open-clean", mix_log(&RigParams::thesis(), 20.0, 101), Profile::report_rig()));
    // Closed loop.
    let t = RigParams { angle_offset_rad: 0.02, ..RigParams::thesis() };
    cases.push(("ref-closed-angle-offset", balance_log(&t, 20.0, &default_taps(20.0), 1), nominal(cur, &[EffectId::AngleOffset])));
    let mut t = RigParams::thesis();
    t.coulomb_n *= 1.5;
    t.breakaway_n *= 1.5;
    t.rail_viscous_n_s_per_m *= 1.5;
    cases.push(("ref-closed-friction-levels", balance_log(&t, 20.0, &default_taps(20.0), 2), Profile::report_rig()));
    cases.push(("ref-closed-clean", balance_log(&RigParams::thesis(), 20.0, &default_taps(20.0), 3), Profile::report_rig()));
    let t = RigParams { pivot_damping_n_m_s_per_rad: 0.04, ..RigParams::thesis() };
    let sine = SineReference { amplitude_m: 0.15, period_s: 1.5 };
    cases.push(("ref-closed-tracking-pivot", balance_log_tracking(&t, 20.0, &default_taps(20.0), Some(sine), 1), Profile::report_rig()));
    // Voltage drive.
    let mut t = RigParams::thesis_voltage();
    t.back_emf_v_s_per_rad *= 1.3;
    cases.push(("ref-voltage-back-emf-high", mix_log(&t, 30.0, 44), nominal(volt, &[])));
    let t = RigParams { command_delay_samples: 2, ..RigParams::thesis_voltage() };
    cases.push(("ref-voltage-delay", mix_log(&t, 30.0, 43), nominal(volt, &[])));
    cases.push(("ref-voltage-closed-delay", balance_log(&RigParams::thesis_voltage(), 20.0, &default_taps(20.0), 1), nominal(volt, &[EffectId::Delay])));
    // Designed experiments: the delay / lag pair's PRBS and the pivot pair's free swing.
    for (name, pair, truth, seed) in [
        ("ref-designed-lag", [EffectId::Delay, EffectId::AmpLag], RigParams { amp_time_constant_s: 0.004, ..RigParams::thesis() }, 32),
        ("ref-designed-pivot", [EffectId::PivotDamping, EffectId::PivotCoulomb], RigParams { pivot_coulomb_n_m: 0.002, ..RigParams::thesis() }, 36),
    ] {
        let rig = Profile::report_rig();
        let step = &sysid::design(&pair, &rig, 30.0)[0];
        let plan = sysid::settle(step, &rig, 1).unwrap().unwrap().plan;
        let log = run_open_loop(&truth, &plan.commands, 0.0, [0.0, 0.0, plan.theta0_rad, 0.0], seed);
        cases.push((name, log, Profile::report_rig()));
    }
    for (name, log, nominal) in cases {
        write_csv(&dir.join(format!("{name}.csv")), &log).unwrap();
        std::fs::write(dir.join(format!("{name}.toml")), nominal.to_toml_string()).unwrap();
        println!("{name}: {} rows", log.len());
    }
}
