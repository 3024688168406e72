//! The host loop against the simulated rig, in virtual time: every fault
//! stops in the cycle that detects it, with the log complete and the CSV
//! replaying through the simulator. These are the safety tests that used
//! to race the real clock (rig_loop.rs kept the real-time smoke tests):
//! here a stall happens only where a test schedules one.

mod common;

use std::sync::atomic::AtomicBool;
use std::time::Duration;

use common::*;
use env_core::{Batch, Profile, Scenario};
use rig::{HostConfig, StopReason};
use rig::flags;
use rig::Policy;
use rig::{SimSpec, Stall};

fn spec(q: &str) -> SimSpec {
    q.parse().unwrap_or_else(|e| panic!("{e}"))
}

fn cycles(o: &SimOutcome) -> Vec<rig::Record> {
    o.log.records.iter().filter(|r| r.has(flags::CYCLE)).copied().collect()
}

#[test]
fn lqr_balances_30_s_every_cycle_logged_and_the_csv_replays_bit_for_bit() {
    let mut policy = lqr();
    let o = run_sim(&SimSpec::new(), policy.as_mut(), &HostConfig::new(30.0), &AtomicBool::new(false));
    let rep = &o.report;
    assert_eq!(rep.reason(), &StopReason::Completed, "{}", rep.reason());
    // Virtual time: no stall, so every deadline from 0 to 30 s is a cycle and none is missed.
    assert_eq!(rep.cycles, 6001);
    assert_eq!(rep.deadline_misses, 0);
    assert_eq!(rep.frames_lost, 0);
    assert!(rep.max_abs_theta_rad < 0.25 && rep.max_abs_x_last_10s_m < 0.25);
    let c = cycles(&o);
    assert_eq!(c.len() as u64, rep.cycles);
    assert!(c.iter().enumerate().all(|(i, r)| r.cycle == i as u64));
    // Replay the CSV's u column through the simulator from the same start.
    let csv = rig::log_to_csv(&o.log).unwrap();
    let mut batch = Batch::new(Profile::report_rig(), Scenario::default(), 1, 0).unwrap();
    let rows: Vec<Vec<f64>> = csv.lines().skip(1).map(|l| l.split(',').take(6).map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 6001);
    for (i, r) in rows.iter().enumerate() {
        assert!((r[0] - i as f64 * 0.005).abs() < 1e-9, "row {i}: t = {}", r[0]);
        let sim = batch.observation(0);
        assert_eq!([sim[0], sim[2], sim[1], sim[3]], [r[2], r[3], r[4], r[5]], "row {i}: observation");
        assert_eq!(batch.state(0).to_array(), o.rig.true_state[i], "row {i}: state");
        batch.step(&[r[1]]).unwrap();
    }
}

#[test]
fn the_same_spec_replays_the_same_run() {
    let s = spec("loss=0.05&jitter=0.002&seed=7&stall=0.5,0.03");
    let run = || {
        let mut p = lqr();
        let o = run_sim(&s, p.as_mut(), &tolerant(2.0), &AtomicBool::new(false));
        // As bytes: a record without a fresh frame has a NaN frame age.
        let bytes: Vec<_> = o.log.records.iter().map(|r| r.to_bytes().to_vec()).collect();
        (o.report.cycles, o.report.frames_lost, o.report.deadline_misses, bytes)
    };
    assert_eq!(run(), run());
}

#[test]
fn packet_loss_and_jitter_are_ridden_out() {
    let mut policy = lqr();
    let o = run_sim(&spec("loss=0.02&jitter=0.0005&seed=3"), policy.as_mut(), &tolerant(3.0), &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!(o.report.frames_lost > 0);
    assert!(o.report.max_abs_theta_rad < 0.25);
}

#[test]
fn disconnect_stops_after_exactly_the_sensor_timeout_and_the_rig_watchdog_zeroes() {
    let mut policy = lqr();
    // The default timeout, 3 periods: no machine stall can trip it here.
    let o = run_sim(&spec("disconnect_at=1.0"), policy.as_mut(), &HostConfig::new(5.0), &AtomicBool::new(false));
    assert!(matches!(o.report.reason(), StopReason::SensorTimeout { periods: 3, .. }), "{}", o.report.reason());
    assert_clean_sim_stop(&o);
    let c = cycles(&o);
    let last_fresh = c.iter().rfind(|r| r.has(flags::FRESH)).unwrap();
    assert_eq!(c.last().unwrap().cycle, last_fresh.cycle + 3);
    // The rig heard nothing from tick 200 on: the watchdog zeroed the motor 3 periods later.
    assert!(o.rig.latched_command[203..].iter().all(|&u| u == 0.0));
    assert!(o.rig.watchdog_ticks > 0);
}

#[test]
fn silence_and_malformed_frames_stop_with_a_sensor_timeout() {
    for (q, malformed) in [("silence_at=1.0", false), ("malformed_at=1.0", true)] {
        let mut policy = lqr();
        let o = run_sim(&spec(q), policy.as_mut(), &HostConfig::new(5.0), &AtomicBool::new(false));
        match o.report.reason() {
            StopReason::SensorTimeout { periods: 3, bad_frames } => assert_eq!(*bad_frames >= 2, malformed, "{q}: {bad_frames}"),
            r => panic!("{q}: expected a sensor timeout, got {r}"),
        }
        assert_clean_sim_stop(&o);
        let stop_t = o.log.records.last().unwrap().t_s;
        assert!((stop_t - 1.02).abs() < 0.011, "{q}: stopped at {stop_t}");
    }
}

#[test]
fn a_sensor_spike_stops_in_the_cycle_that_reads_it() {
    let mut policy = lqr();
    let o = run_sim(&spec("spike_at=1.0&spike_rad=0.4"), policy.as_mut(), &HostConfig::new(5.0), &AtomicBool::new(false));
    assert!(matches!(o.report.reason(), StopReason::SensorSpike { .. }), "{}", o.report.reason());
    assert_clean_sim_stop(&o);
    // The spiked sample is tick 200 (seq 201): the stop cycle is the one that read it.
    let last = o.log.records.last().unwrap();
    assert!(last.has(flags::FRESH));
    assert_eq!(last.sensor_seq, 201);
}

#[test]
fn the_soft_limit_stops_and_commands_are_clamped_to_the_amplifier_limit() {
    let mut policy = FnPolicy { f: |_: &[f64; 4]| 100.0, range_rad: 10.0 };
    let o = run_sim(&SimSpec::new(), &mut policy, &HostConfig::new(5.0), &AtomicBool::new(false));
    assert!(matches!(o.report.reason(), StopReason::SoftLimit { x_m } if *x_m >= 0.5), "{}", o.report.reason());
    assert_clean_sim_stop(&o);
    let c = cycles(&o);
    assert!(c[c.len() - 2].obs[0] < 0.5);
    assert!(c[..c.len() - 1].iter().all(|r| (r.command - 12.0).abs() < 1e-3));
}

#[test]
fn the_angle_range_stops() {
    let mut policy = FnPolicy { f: |_: &[f64; 4]| 0.0, range_rad: 0.5 };
    let o = run_sim(&spec("initial=0,0,0.3,0"), &mut policy, &HostConfig::new(5.0), &AtomicBool::new(false));
    assert!(matches!(o.report.reason(), StopReason::AngleOutOfRange { .. }), "{}", o.report.reason());
    assert_clean_sim_stop(&o);
    let c = cycles(&o);
    assert!(c[c.len() - 2].obs[2].abs() <= 0.5 && c[c.len() - 1].obs[2].abs() > 0.5);
}

/// A policy that sets the Ctrl-C flag at a given cycle (as the signal
/// handler would, between two cycles).
struct CtrlCAt<'a> {
    inner: Box<dyn Policy>,
    at_cycle: u64,
    n: u64,
    flag: &'a AtomicBool,
}

impl Policy for CtrlCAt<'_> {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        self.n += 1;
        if self.n == self.at_cycle {
            self.flag.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        self.inner.act(obs)
    }
    fn name(&self) -> String {
        "ctrl-c".into()
    }
    fn operating_range_rad(&self) -> f64 {
        0.5
    }
}

#[test]
fn ctrl_c_stops_in_the_next_cycle() {
    let stop = AtomicBool::new(false);
    let mut policy = CtrlCAt { inner: lqr(), at_cycle: 200, n: 0, flag: &stop };
    let o = run_sim(&SimSpec::new(), &mut policy, &HostConfig::new(5.0), &stop);
    assert_eq!(o.report.reason(), &StopReason::UserStop);
    assert_clean_sim_stop(&o);
    assert_eq!(o.report.cycles, 201, "the cycle after the flag is the stop");
}

/// A policy that takes `compute` of (virtual) time per call.
struct Slow {
    clock: std::sync::Arc<rig::SimClock>,
    compute: Duration,
}

impl Policy for Slow {
    fn act(&mut self, _: &[f64; 4]) -> f64 {
        self.clock.spend(self.compute);
        0.0
    }
    fn name(&self) -> String {
        "slow".into()
    }
    fn operating_range_rad(&self) -> f64 {
        // The pendulum falls without control: the run is about the deadline.
        f64::INFINITY
    }
}

fn run_slow(spec: &SimSpec, compute_ms: u64, cfg: &HostConfig) -> (rig::RunReport, rig::LogContents) {
    let mut sim = rig::Sim::start(spec).unwrap();
    let mut p = Slow { clock: sim.clock.clone(), compute: Duration::from_millis(compute_ms) };
    let mut recs = Vec::new();
    let rep = rig::run_loop(&mut sim.host_link, &model(), &mut p, cfg, Some(&mut recs), &AtomicBool::new(false), &mut |_| {}).unwrap();
    let meta = rig::Meta::new();
    (rep, rig::parse_log(&rig::encode_log(&meta, &recs)).unwrap())
}

#[test]
fn missed_deadlines_in_a_row_stop_after_exactly_the_limit() {
    // 3 ms of compute against the 2.5 ms deadline (half the 5 ms period).
    let (rep, log) = run_slow(&SimSpec::new(), 3, &HostConfig::new(5.0));
    assert!(matches!(rep.reason(), StopReason::DeadlineMisses { in_a_row: 6 }), "{}", rep.reason());
    let c: Vec<_> = log.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    assert_eq!(c.len(), 6);
    assert!(c.iter().all(|r| r.has(flags::MISSED)));
    assert!(c.last().unwrap().has(flags::STOP));
    // 2 ms is inside the deadline: no miss at all.
    let (rep, _) = run_slow(&SimSpec::new(), 2, &HostConfig::new(1.0));
    assert_eq!((rep.reason(), rep.deadline_misses), (&StopReason::Completed, 0));
}

#[test]
fn the_deadline_follows_the_control_period() {
    // A 10 ms rig: the deadline is 5 ms, so 3 ms of compute misses nothing.
    let s = spec("set=rig.control_period_s:0.01");
    let mut p = env_core::Profile::report_rig();
    p.set("rig.control_period_s", 0.01).unwrap();
    let m = env_core::Model::from_profile(&p).unwrap();
    let mut sim = rig::Sim::start(&s).unwrap();
    let mut policy = Slow { clock: sim.clock.clone(), compute: Duration::from_millis(3) };
    let rep = rig::run_loop(&mut sim.host_link, &m, &mut policy, &HostConfig::new(1.0), None, &AtomicBool::new(false), &mut |_| {}).unwrap();
    assert_eq!(rep.reason(), &StopReason::Completed, "{}", rep.reason());
    assert_eq!(rep.deadline_misses, 0);
    assert_eq!(rep.cycles, 101);
}

#[test]
fn a_host_stall_is_counted_and_ridden_out_or_stopped() {
    // A 20 ms stall: four deadlines pass, counted as missed, and the loop goes on (limit 5).
    let mut s = SimSpec::new();
    s.stalls.push(Stall { at_s: 1.0, length_s: 0.02 });
    let mut policy = lqr();
    let o = run_sim(&s, policy.as_mut(), &HostConfig::new(3.0), &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!((3..=5).contains(&o.report.deadline_misses), "{} misses", o.report.deadline_misses);
    // A 50 ms stall is more than the sensor timeout can ride out: a clean stop.
    let mut s = SimSpec::new();
    s.stalls.push(Stall { at_s: 1.0, length_s: 0.05 });
    let mut policy = lqr();
    let o = run_sim(&s, policy.as_mut(), &HostConfig::new(3.0), &AtomicBool::new(false));
    assert!(o.report.reason().is_safety_stop(), "{}", o.report.reason());
    assert_clean_sim_stop(&o);
}

#[test]
fn misses_across_a_stall_are_in_a_row_and_a_half_second_stall_stops_a_run_allowing_5() {
    // Issue 34: a 0.5 s stall (SIGSTOP) counted 100 misses and ended "run
    // completed": the on-time cycle after it reset the count before the check.
    // At every phase of the cycle: a stall from 1.0015 to 1.0035 s (in the
    // cycle's wait) ended "run completed" with 99 misses before.
    let mut cfg = HostConfig::new(3.0);
    cfg.sensor_timeout_periods = 1000; // only the deadline check can stop it
    for at_s in [1.0, 1.001, 1.0015, 1.002, 1.0025, 1.003, 1.0035, 1.004] {
        let mut s = SimSpec::new();
        s.stalls.push(Stall { at_s, length_s: 0.5 });
        let mut policy = lqr();
        let o = run_sim(&s, policy.as_mut(), &cfg, &AtomicBool::new(false));
        match o.report.reason() {
            StopReason::DeadlineMisses { in_a_row } => assert!(*in_a_row >= 99, "stall at {at_s} s: {in_a_row} in a row"),
            r => panic!("stall at {at_s} s: expected a deadline-miss stop, got {r}"),
        }
        assert_clean_sim_stop(&o);
        let stop_t = o.log.records.last().unwrap().t_s;
        assert!((0.99..1.52).contains(&stop_t), "stall at {at_s} s: stopped at {stop_t} s, not right after the stall");
    }
    // A stall of 4 periods in a run that allows 5 still rides through.
    let mut s = SimSpec::new();
    s.stalls.push(Stall { at_s: 1.0, length_s: 0.02 });
    let mut policy = lqr();
    let o = run_sim(&s, policy.as_mut(), &cfg, &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
}

#[test]
fn duplicated_reordered_and_corrupted_datagrams_are_read_once_in_order() {
    let mut policy = lqr();
    let o = run_sim(&spec("link_duplicate=0.2&link_jitter=0.004&link_corrupt=0.01&seed=5"), policy.as_mut(), &tolerant(3.0), &AtomicBool::new(false));
    assert!(!matches!(o.report.reason(), StopReason::SensorSpike { .. }), "{}", o.report.reason());
    let fresh: Vec<u32> = o.log.records.iter().filter(|r| r.has(flags::FRESH)).map(|r| r.sensor_seq).collect();
    assert!(fresh.windows(2).all(|w| w[1] > w[0]), "each sample once, in order");
    assert!(o.report.bad_frames > 0);
}
