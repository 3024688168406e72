//! The host loop against the virtual rig on loopback, in real time: the
//! report's LQR balances, the log holds every cycle, the CSV replays in the
//! simulator, and every fault ends in a clean stop.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use common::*;
use env_core::{Batch, InitialState, Profile, Scenario};
use rig::host::{HostConfig, StopReason};
use rig::log::flags;
use rig::virtual_rig::VirtualRigConfig;

/// The sensor timeout under test. The default is 3 periods; this shared,
/// non-real-time machine stalls a loop for up to ~150 ms now and then, so
/// the tests use 20 periods (100 ms) to check the same mechanism.
const TIMEOUT_PERIODS: u32 = 20;

fn timeouts(seconds: f64) -> HostConfig {
    let mut c = tolerant(seconds);
    c.sensor_timeout_periods = TIMEOUT_PERIODS;
    c
}

fn rig_cfg() -> VirtualRigConfig {
    VirtualRigConfig::new(Profile::report_rig())
}

/// CSV rows as numbers, by column name.
fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(|v| if v.is_empty() { f64::NAN } else { v.parse().unwrap() }).collect()).collect();
    (header, rows)
}

#[test]
fn lqr_balances_30_s_log_holds_every_cycle_and_the_csv_replays() {
    let _g = serial();
    let mut policy = lqr();
    let o = run(rig_cfg(), policy.as_mut(), &tolerant(30.0), "balance");
    let rep = &o.report;
    assert_eq!(rep.reason(), &StopReason::Completed, "{}", rep.reason());
    assert!(rep.max_abs_theta_rad < 0.25, "max |theta| {}", rep.max_abs_theta_rad);
    assert!(rep.max_abs_x_last_10s_m < 0.25, "|x| over the last 10 s {}", rep.max_abs_x_last_10s_m);
    // Every cycle is in the log, in order, once.
    let cycles: Vec<_> = o.log.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    assert_eq!(cycles.len() as u64, rep.cycles);
    // Deadlines a machine stall skipped are not cycles; most of 6000 must run.
    assert!(rep.cycles >= 5400, "{} cycles", rep.cycles);
    for (i, r) in cycles.iter().enumerate() {
        assert_eq!(r.cycle, i as u64);
    }
    assert_eq!(rep.frames_lost, 0);

    // The CSV: one row per sample from the episode's start, at 200 Hz.
    let csv = rig::log::to_csv(&o.log).unwrap();
    assert!(csv.starts_with("t,u,x,theta,x_dot,theta_dot,"));
    let (h, rows) = parse_csv(&csv);
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (t, u, x, th, xd, thd) = (col("t"), col("u"), col("x"), col("theta"), col("x_dot"), col("theta_dot"));
    assert!(rows.len() >= 5400, "{} rows", rows.len());
    for (i, r) in rows.iter().enumerate() {
        assert!((r[t] - i as f64 * 0.005).abs() < 1e-9, "row {i}: t = {}", r[t]);
    }
    // Replay the u column through the simulator from the same start: the
    // observations must be the ones the host computed from raw counts.
    let mut batch = Batch::new(Profile::report_rig(), Scenario::default(), 1, 0).unwrap();
    let mut worst = 0.0f64;
    for (i, r) in rows.iter().enumerate() {
        let sim = batch.observation(0);
        for (j, c) in [x, xd, th, thd].into_iter().enumerate() {
            worst = worst.max((sim[j] - r[c]).abs());
        }
        let truth = batch.state(0).to_array();
        assert_eq!(truth, o.rig.true_state[i], "row {i}: replayed state differs from the virtual rig's");
        batch.step(&[r[u]]).unwrap();
    }
    assert!(worst < 1e-12, "replayed observations differ by {worst}");
}

#[test]
fn serial_link_over_a_pseudo_terminal_balances() {
    let _g = serial();
    let (rig_end, host_end, _path) = rig::transport::SerialTransport::pty_pair().unwrap();
    let mut policy = lqr();
    let o = run_with(rig_cfg(), Some((Box::new(rig_end), Box::new(host_end))), policy.as_mut(), &tolerant(3.0), "serial", Arc::new(AtomicBool::new(false)));
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!(o.report.frames_received >= 500, "{} frames", o.report.frames_received);
    assert!(o.report.max_abs_theta_rad < 0.25);
}

#[test]
fn packet_loss_and_jitter_are_ridden_out() {
    let _g = serial();
    let mut cfg = rig_cfg();
    cfg.faults.loss_probability = 0.02;
    cfg.faults.jitter_s = 0.0005;
    cfg.faults.seed = 3;
    let mut policy = lqr();
    let o = run(cfg, policy.as_mut(), &tolerant(3.0), "loss");
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!(o.report.frames_lost > 0, "some frames were dropped");
    assert!(o.report.max_abs_theta_rad < 0.25);
}

#[test]
fn disconnect_stops_with_a_sensor_timeout_and_the_rig_watchdog_zeroes() {
    let _g = serial();
    let make = || {
        let mut cfg = rig_cfg();
        cfg.faults.disconnect_at_s = Some(1.0);
        cfg
    };
    let mut policy = lqr();
    let o = run_fault(&make, policy.as_mut(), &timeouts(5.0), "disconnect", 1.0, None);
    match o.report.reason() {
        StopReason::SensorTimeout { periods: TIMEOUT_PERIODS, .. } => {}
        r => panic!("expected a sensor timeout, got: {r}"),
    }
    assert!(o.report.reason().to_string().contains("no valid sensor frame for 20 periods"));
    assert_clean_stop(&o);
    // The stop came TIMEOUT_PERIODS periods after the last frame.
    let recs = &o.log.records;
    let last_fresh = recs.iter().rfind(|r| r.has(flags::FRESH) && r.has(flags::CYCLE)).unwrap();
    assert_eq!(recs.last().unwrap().cycle, last_fresh.cycle + TIMEOUT_PERIODS as u64);
    // The rig heard nothing after 1 s: its watchdog zeroed the motor 3 periods on.
    let cut = 200;
    assert!(o.rig.latched_command[cut + 3..].iter().all(|&u| u == 0.0));
    assert!(o.rig.watchdog_ticks > 0);
}

#[test]
fn silence_stops_with_a_sensor_timeout() {
    let _g = serial();
    let make = || {
        let mut cfg = rig_cfg();
        cfg.faults.silence_at_s = Some(1.0);
        cfg
    };
    let mut policy = lqr();
    let o = run_fault(&make, policy.as_mut(), &timeouts(5.0), "silence", 1.0, None);
    assert!(matches!(o.report.reason(), StopReason::SensorTimeout { .. }), "{}", o.report.reason());
    assert_clean_stop(&o);
}

#[test]
fn malformed_frames_stop_with_a_sensor_timeout_naming_them() {
    let _g = serial();
    let make = || {
        let mut cfg = rig_cfg();
        cfg.faults.malformed_at_s = Some(1.0);
        cfg
    };
    let mut policy = lqr();
    let o = run_fault(&make, policy.as_mut(), &timeouts(5.0), "malformed", 1.0, None);
    match o.report.reason() {
        StopReason::SensorTimeout { bad_frames, .. } => assert!(*bad_frames >= 2, "{bad_frames} bad frames"),
        r => panic!("expected a sensor timeout, got: {r}"),
    }
    assert!(o.report.reason().to_string().contains("malformed"));
    assert_clean_stop(&o);
}

#[test]
fn sensor_spike_stops_in_the_cycle_that_sees_it() {
    let _g = serial();
    let mut cfg = rig_cfg();
    cfg.faults.spike_at_s = Some(1.0);
    cfg.faults.spike_rad = 0.4;
    let mut policy = lqr();
    let o = run(cfg, policy.as_mut(), &tolerant(5.0), "spike");
    assert!(matches!(o.report.reason(), StopReason::SensorSpike { .. }), "{}", o.report.reason());
    assert_clean_stop(&o);
    // The stop cycle is the one that read the spiked sample (tick 200, seq
    // 201): no cycle before it had seen that sample. (After a stall a cycle
    // may drain two samples, so its newest may be 202.)
    let last = o.log.records.last().unwrap();
    assert!(last.has(flags::FRESH));
    assert!((201..=203).contains(&last.sensor_seq), "stop cycle's sample {}", last.sensor_seq);
    let before: Vec<_> = o.log.records.iter().filter(|r| r.has(flags::CYCLE) && !r.has(flags::STOP)).collect();
    assert!(before.iter().all(|r| r.sensor_seq < 201));
}

#[test]
fn soft_limit_stops_and_the_host_clamps_to_the_amplifier_limit() {
    let _g = serial();
    // A policy that pushes far beyond the amplifier's 12 A, with no angle limit.
    let mut policy = FnPolicy { f: |_: &[f64; 4]| 100.0, range_rad: 10.0 };
    let o = run(rig_cfg(), &mut policy, &tolerant(5.0), "soft-limit");
    match o.report.reason() {
        StopReason::SoftLimit { x_m } => assert!(*x_m >= 0.5),
        r => panic!("expected the soft limit, got: {r}"),
    }
    assert_clean_stop(&o);
    let cycles: Vec<_> = o.log.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    let before = cycles[cycles.len() - 2];
    assert!(before.obs[0] < 0.5, "the cycle before the stop was inside the limit");
    assert!(cycles[cycles.len() - 1].obs[0] >= 0.5);
    for r in &cycles[..cycles.len() - 1] {
        assert!((r.command - 12.0).abs() < 1e-3, "command {} not clamped to 12 A", r.command);
    }
}

#[test]
fn angle_outside_the_operating_range_stops() {
    let _g = serial();
    let mut cfg = rig_cfg();
    cfg.scenario = Scenario { initial: InitialState::fixed([0.0, 0.0, 0.3, 0.0]), kicks: vec![] };
    // No control: the pendulum falls past 0.5 rad.
    let mut policy = FnPolicy { f: |_: &[f64; 4]| 0.0, range_rad: 0.5 };
    let o = run(cfg, &mut policy, &tolerant(5.0), "angle");
    assert!(matches!(o.report.reason(), StopReason::AngleOutOfRange { .. }), "{}", o.report.reason());
    assert_clean_stop(&o);
    assert!(o.log.records.last().unwrap().obs[2].abs() > 0.5);
}

#[test]
fn ctrl_c_stops_within_one_period() {
    let _g = serial();
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    let t = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(1000));
        s.store(true, Ordering::Relaxed);
    });
    let mut policy = lqr();
    let o = run_fault(&rig_cfg, policy.as_mut(), &tolerant(5.0), "ctrl-c", 1.0, Some(stop));
    t.join().unwrap();
    assert_eq!(o.report.reason(), &StopReason::UserStop);
    assert!(o.report.reason().to_string().contains("Ctrl-C"));
    assert_clean_stop(&o);
}

#[test]
fn missed_deadlines_in_a_row_stop() {
    let _g = serial();
    // A policy slower than the 2.5 ms deadline.
    let mut policy = FnPolicy {
        f: |_: &[f64; 4]| {
            std::thread::sleep(std::time::Duration::from_millis(3));
            0.0
        },
        range_rad: 1.0,
    };
    let mut cfg = HostConfig::new(5.0);
    cfg.sensor_timeout_periods = 40;
    let o = run(rig_cfg(), &mut policy, &cfg, "deadline");
    assert!(matches!(o.report.reason(), StopReason::DeadlineMisses { in_a_row } if *in_a_row >= 6), "{}", o.report.reason());
    assert_clean_stop(&o);
    // The run of misses that stopped it is in the log: the last six cycles
    // missed. (Earlier cycles may not have: after a machine stall the loop
    // re-anchors, and a cycle can then start with time to spare.)
    let cycles: Vec<_> = o.log.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    assert!(cycles.len() >= 6 && cycles[cycles.len() - 6..].iter().all(|r| r.has(flags::MISSED)));
}
