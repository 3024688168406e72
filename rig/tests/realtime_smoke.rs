//! Real-time smoke tests: the host loop and the virtual rig on this
//! machine's clock, over loopback UDP and a pseudo-terminal. They check the
//! real transports and the real clock's waits, not the safety logic (that
//! runs in virtual time: sim_faults.rs, sim_harness.rs), and they ride out
//! stalls of the machine up to 0.5 s: a hanging pendulum with no command
//! cannot be lost by a stall, the sensor timeout is 100 periods and the
//! miss limit is off. No assertion reads the clock.

mod common;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use common::*;
use env_core::{Batch, InitialState, Profile, Scenario};
use rig::{HostConfig, StopReason};
use rig::flags;
use rig::VirtualRigConfig;

fn hanging() -> VirtualRigConfig {
    let mut c = VirtualRigConfig::new(Profile::report_rig());
    c.scenario = Scenario { initial: InitialState::fixed([0.0, 0.0, std::f64::consts::PI, 0.0]), kicks: vec![] };
    c
}

fn stall_proof(seconds: f64) -> HostConfig {
    let mut c = tolerant(seconds);
    c.max_consecutive_misses = 100_000;
    c
}

/// The log holds every cycle once, in order, and its CSV's `u` column
/// replayed through the simulator gives the rig's true states.
fn check_log_and_replay(o: &Outcome) {
    let cycles: Vec<_> = o.log.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    assert_eq!(cycles.len() as u64, o.report.cycles);
    assert!(cycles.iter().enumerate().all(|(i, r)| r.cycle == i as u64));
    assert_eq!(o.log.corrupt, 0);
    let csv = rig::log_to_csv(&o.log).unwrap();
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').take(2).map(|v| v.parse().unwrap()).collect()).collect();
    let mut sc = Scenario::default();
    sc.initial = InitialState::fixed([0.0, 0.0, std::f64::consts::PI, 0.0]);
    let mut batch = Batch::new(Profile::report_rig(), sc, 1, 0).unwrap();
    for (i, r) in rows.iter().enumerate().filter(|(i, _)| *i < o.rig.true_state.len()) {
        // A lost frame leaves a gap in t; the replay follows the rig's ticks.
        let tick = (r[0] / 0.005).round() as usize;
        if tick != i {
            break;
        }
        assert_eq!(batch.state(0).to_array(), o.rig.true_state[i], "row {i}");
        batch.step(&[r[1]]).unwrap();
    }
}

#[test]
fn udp_loopback_runs_and_logs_every_cycle() {
    let _g = serial();
    let mut policy = FnPolicy { f: |_: &[f64; 4]| 0.0, range_rad: f64::INFINITY };
    let o = run(hanging(), &mut policy, &stall_proof(2.0), "smoke-udp");
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!(o.report.frames_received > 0);
    check_log_and_replay(&o);
}

#[test]
fn serial_link_over_a_pseudo_terminal_runs() {
    let _g = serial();
    let (rig_end, host_end, _path) = rig::SerialTransport::pty_pair().unwrap();
    let mut policy = FnPolicy { f: |_: &[f64; 4]| 0.0, range_rad: f64::INFINITY };
    let stop = Arc::new(AtomicBool::new(false));
    let o = run_with(hanging(), Some((Box::new(rig_end), Box::new(host_end))), &mut policy, &stall_proof(2.0), "smoke-serial", stop);
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!(o.report.frames_received > 0);
    check_log_and_replay(&o);
}
