//! The command round trip, from the rig's echo, stops a run whose link is
//! slow (issue 34: a 100 ms link delay gave a 21-period command round trip
//! in the host's own log, yet "deadline misses: 0", theta reaching 0.263
//! rad). The bound is the sensor timeout plus a period (20 ms by default);
//! the host's own stalls are the deadline check's and add nothing to it, and
//! a stall of the virtual rig, which pauses its sample clock, adds nothing
//! either (the real-time loopback tests' risk on a loaded machine). On the
//! simulated rig and link, in virtual time.

mod common;

use std::sync::atomic::AtomicBool;

use common::*;
use rig::{HostConfig, SimSpec, Stall, StopReason};

/// The control period, us.
const PERIOD_US: f64 = 5000.0;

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

/// Runs the LQR for 3 s with `cfg` on a rig whose own thread stalls
/// (`rig_stall`), and the host's too if `host_also` (the whole machine).
fn with_rig_stall(at_s: f64, length_s: f64, host_also: bool, cfg: &HostConfig) -> SimOutcome {
    let mut s = SimSpec::new();
    s.rig_stalls.push(Stall { at_s, length_s });
    if host_also {
        s.stalls.push(Stall { at_s, length_s });
    }
    let mut policy = lqr();
    run_sim(&s, policy.as_mut(), cfg, &AtomicBool::new(false))
}

#[test]
fn a_stalled_virtual_rig_adds_nothing_to_the_round_trip() {
    // The rig's thread (or the whole machine) descheduled for 4-100 ms at every phase of the cycle.
    // The virtual rig's sample clock stands still through its stall, so no command is seen
    // latched later than the tick after its sample came: a round trip of at most two periods
    // (a rig time read from the wall clock would count the stall). With the default bound (20 ms)
    // a stall the sensor timeout cannot ride out is that stop's; with the real-time tests'
    // tolerant timeouts (100 periods, a bound of 505 ms) every one rides through.
    for length_s in [0.004, 0.008, 0.012, 0.03, 0.1] {
        for phase in 0..5 {
            let at_s = 1.0 + 0.001 * phase as f64;
            for host_also in [false, true] {
                let what = format!("{} ms stall of the {} at {at_s} s", length_s * 1e3, if host_also { "machine" } else { "rig" });
                let o = with_rig_stall(at_s, length_s, host_also, &HostConfig::new(3.0));
                match o.report.reason() {
                    StopReason::Completed | StopReason::SensorTimeout { .. } | StopReason::DeadlineMisses { .. } => {}
                    r => panic!("{what}, default bounds: {r}"),
                }
                assert!(o.report.max_round_trip_us <= 2.0 * PERIOD_US, "{what}, default bounds: round trip {} us", o.report.max_round_trip_us);
                let o = with_rig_stall(at_s, length_s, host_also, &tolerant(3.0));
                assert_eq!(o.report.reason(), &StopReason::Completed, "{what}, tolerant bounds: {}", o.report.reason());
                assert!(o.report.max_round_trip_us <= 2.0 * PERIOD_US, "{what}, tolerant bounds: round trip {} us", o.report.max_round_trip_us);
                assert!(o.rig.stalls >= u64::from(length_s > 0.01), "{what}: the rig paused its clock");
            }
        }
    }
}

#[test]
fn a_rig_stall_is_a_sim_spec_key() {
    let s = spec("rig_stall=1.0,0.03&rig_stall=2,0.1");
    assert_eq!(s.rig_stalls, vec![Stall { at_s: 1.0, length_s: 0.03 }, Stall { at_s: 2.0, length_s: 0.1 }]);
    let e = "rig_stall=1.0,-1".parse::<SimSpec>().unwrap_err().to_string();
    assert!(e.contains("rig_stall length") && e.contains("[0, 60]"), "{e}");
}
