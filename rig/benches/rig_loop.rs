//! The host loop against the virtual rig on loopback at 200 Hz, with the
//! report's LQR in the loop: p50 / p99 / max period error, command latency,
//! missed deadlines; once unsigned and once signed (the authenticated
//! session), in the same run, so that the cost of signing is the
//! difference of the two (its p99 added latency), beside the time one
//! frame's seal and check take on their own. RIG_BENCH_SECONDS sets each
//! run's length (default 30 s).
//!
//! `cargo bench -p rig --bench rig_loop`. Target: p99 period error <= 100 us,
//! no missed deadline. The loops run under SCHED_FIFO when allowed; a busy
//! machine without a real-time kernel still shows stalls in the max.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use env_core::{Batch, Model, Profile, Scenario};
use rig::{HostConfig, RunReport};
use rig::Samples;
use rig::{Key, Link, RealClock, Role, Security, UdpTransport};
use rig::VirtualRigConfig;
use rig::{decode_sealed, encode_sealed, CommandFrame, Frame, Message, Seal};

/// One run of `seconds` over loopback with both ends on `security`.
fn run(model: &Model, profile: &Profile, security: Security, seconds: f64) -> RunReport {
    let mut rig_cfg = VirtualRigConfig::new(profile.clone());
    rig_cfg.max_episodes = Some(1);
    rig_cfg.idle_timeout_s = Some(5.0);
    rig_cfg.security = security.clone();
    let rig::Loopback { addr, stop: rig_stop, thread: rig } = rig::spawn_loopback(rig_cfg).unwrap();
    let mut cfg = HostConfig::new(seconds);
    // Measure, do not stop: report every miss instead.
    cfg.max_consecutive_misses = 100_000;
    cfg.sensor_timeout_periods = 200;
    let model = *model;
    let host = std::thread::Builder::new()
        .name("rig-host-loop".into())
        .spawn(move || {
            let stop = AtomicBool::new(false);
            let mut policy = rig::policy_by_name("lqr").unwrap();
            let t = Box::new(UdpTransport::connect(addr).unwrap());
            let mut link = Link::secured(t, RealClock::new(), security, Role::Host);
            rig::run_loop(&mut link, &model, policy.as_mut(), &cfg, None, &stop, &mut |_| {}).unwrap()
        })
        .unwrap();
    let rep = host.join().unwrap();
    let episodes = rig.join().unwrap().unwrap();
    rig_stop.store(true, Ordering::Relaxed);
    println!("  stop: {}; cycles {}  frames {}  lost {}  resyncs {}  rig stalls {}", rep.reason(), rep.cycles, rep.frames_received, rep.frames_lost, rep.resyncs, episodes[0].stalls);
    rep
}

fn print_run(name: &str, rep: &RunReport, model: &Model) {
    let late = |s: &Samples, us: f64| s.us.iter().filter(|&&v| v > us).count();
    println!("{name}: period error     {}", rep.period_error.summary());
    println!("{name}: command latency  {}", rep.compute.summary());
    println!(
        "{name}: period error > 100 us: {} cycles, > 1 ms: {} cycles; missed deadlines: {} (deadline {:.1} ms)",
        late(&rep.period_error, 100.0),
        late(&rep.period_error, 1000.0),
        rep.deadline_misses,
        HostConfig::new(1.0).deadline_s(model) * 1e3
    );
}

/// Microseconds per frame to seal and encode, and to decode and check, a command frame.
fn seal_cost(key: Option<&Key>) -> (f64, f64) {
    let n = 200_000u32;
    let f = Frame { seq: 1, time_us: 5, msg: Message::Command(CommandFrame { set_point_code: 123, enable: true, sensor_seq: 7 }) };
    let t0 = Instant::now();
    let mut last = encode_sealed(&f, Seal::default(), key);
    for i in 0..n {
        last = encode_sealed(&Frame { seq: i, ..f }, Seal { signed: key.is_some(), link_id: 1, timestamp: i as u64 }, key);
    }
    let enc = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
    let t0 = Instant::now();
    let mut ok = 0u32;
    for _ in 0..n {
        ok += decode_sealed(std::hint::black_box(&last), key).map(|(r, _)| r.authentic as u32).unwrap_or(0);
    }
    let dec = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
    assert_eq!(ok, if key.is_some() { n } else { 0 });
    (enc, dec)
}

fn main() {
    let seconds: f64 = std::env::var("RIG_BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(30.0);
    let profile = Profile::report_rig();
    let model = Batch::new(profile.clone(), Scenario::default(), 1, 0).unwrap().slot(0).model;
    let key = Key::for_simulation(42);
    let (ue, ud) = seal_cost(None);
    let (se, sd) = seal_cost(Some(&key));
    println!("one command frame: encode {ue:.3} us unsigned, {se:.3} us signed; decode {ud:.3} us unsigned, {sd:.3} us signed and checked");
    println!("rig loop benchmark: 2 x {seconds} s at 200 Hz, lqr, virtual rig on loopback, unsigned then signed");
    let unsigned = run(&model, &profile, Security::Unsigned, seconds);
    let signed = run(&model, &profile, Security::Signed(key), seconds);
    print_run("unsigned", &unsigned, &model);
    print_run("signed  ", &signed, &model);
    let p99 = |r: &RunReport| r.compute.summary().p99;
    println!(
        "signing: command latency p99 {:.1} us signed against {:.1} us unsigned: {:+.1} us added (period 5000 us)",
        p99(&signed),
        p99(&unsigned),
        p99(&signed) - p99(&unsigned)
    );
    println!("max |theta| {:.4} rad, max |x| {:.4} m (signed run)", signed.max_abs_theta_rad, signed.max_abs_x_m);
}
