//! The command round trip, from the rig's echo, stops a run whose link is
//! slow (issue 34: a 100 ms link delay gave a 21-period command round trip
//! in the host's own log, yet "deadline misses: 0", theta reaching 0.263
//! rad). The bound is the sensor timeout plus a period (20 ms by default);
//! the host's own stalls are the deadline check's and add nothing to it. On
//! the simulated rig and link, in virtual time.

mod common;

use std::sync::atomic::AtomicBool;

use common::*;
use rig::{HostConfig, SimSpec, Stall, StopReason};

fn spec(q: &str) -> SimSpec {
    q.parse().unwrap_or_else(|e| panic!("{q}: {e}"))
}

fn round_trip_stop(q: &str) -> (f64, f64, f64) {
    let mut policy = lqr();
    let o = run_sim(&spec(q), policy.as_mut(), &HostConfig::new(3.0), &AtomicBool::new(false));
    assert_clean_sim_stop(&o);
    let stop_t = o.log.records.last().unwrap().t_s;
    match o.report.reason() {
        StopReason::CommandRoundTrip { round_trip_s, bound_s } => (*round_trip_s, *bound_s, stop_t),
        r => panic!("{q}: expected a round-trip stop, got {r} (deadline misses {})", o.report.deadline_misses),
    }
}

#[test]
fn a_slow_link_stops_the_run_on_its_command_round_trip() {
    // The probe's 100 ms delay of the rig's frames: stopped within a few periods of the first reading.
    let (rt, bound, t) = round_trip_stop("delay=0.1");
    assert!((bound - 0.02).abs() < 1e-12, "bound {bound}");
    assert!(rt > bound && rt < 0.04, "round trip {rt} s");
    assert!(t < 0.15, "stopped at {t} s");
    // 30 ms each way on the link.
    let (rt, _, t) = round_trip_stop("link_delay=0.03");
    assert!(rt > 0.02 && t < 0.1, "round trip {rt} s at {t} s");
}

#[test]
fn a_link_within_the_bound_and_a_stalled_host_ride_through() {
    // 2 ms each way: a round trip of about a period.
    let mut policy = lqr();
    let o = run_sim(&spec("link_delay=0.002"), policy.as_mut(), &HostConfig::new(3.0), &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!(o.report.max_round_trip_us > 1000.0 && o.report.max_round_trip_us <= 10_000.0, "{} us", o.report.max_round_trip_us);
    // A host stall of 100 ms (20 periods, five times the bound) at every phase of the cycle: the
    // deadline check's business (allowed here), not the link's.
    let mut cfg = HostConfig::new(3.0);
    cfg.max_consecutive_misses = 1000;
    for at_s in [1.0, 1.001, 1.002, 1.003, 1.004] {
        let mut s = SimSpec::new();
        s.stalls.push(Stall { at_s, length_s: 0.1 });
        let mut policy = lqr();
        let o = run_sim(&s, policy.as_mut(), &cfg, &AtomicBool::new(false));
        assert!(!matches!(o.report.reason(), StopReason::CommandRoundTrip { .. }), "stall at {at_s} s: {}", o.report.reason());
        assert!(o.report.max_round_trip_us <= 10_000.0, "stall at {at_s} s: round trip {} us", o.report.max_round_trip_us);
    }
}

#[test]
fn the_summary_tells_the_round_trip() {
    let d = rig::Deployment { report: rig::RunReport { max_round_trip_us: 12_345.0, ..Default::default() }, log_records: 0, live: None };
    assert!(rig::summary(&d).iter().any(|l| l.contains("command round trip max 12.3 ms")), "{:?}", rig::summary(&d));
}
