//! The host loop against the virtual rig on loopback, 60 s at 200 Hz (set
//! RIG_BENCH_SECONDS to change), with the report's LQR in the loop:
//! p50 / p99 / max period error, command latency, frame age, missed deadlines.
//!
//! `cargo bench -p rig --bench rig_loop`. Target: p99 period error <= 100 us,
//! no missed deadline. The loops run under SCHED_FIFO when allowed; a busy
//! machine without a real-time kernel still shows stalls in the max.

use std::sync::atomic::{AtomicBool, Ordering};

use env_core::{Batch, Profile, Scenario};
use rig::HostConfig;
use rig::Samples;
use rig::{Link, UdpTransport};
use rig::VirtualRigConfig;

fn main() {
    let seconds: f64 = std::env::var("RIG_BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let profile = Profile::report_rig();
    let model = Batch::new(profile.clone(), Scenario::default(), 1, 0).unwrap().slot(0).model;
    let mut rig_cfg = VirtualRigConfig::new(profile);
    rig_cfg.max_episodes = Some(1);
    rig_cfg.idle_timeout_s = Some(5.0);
    let rig::Loopback { addr, stop: rig_stop, thread: rig } = rig::spawn_loopback(rig_cfg).unwrap();

    let mut cfg = HostConfig::new(seconds);
    // Measure, do not stop: report every miss instead.
    cfg.max_consecutive_misses = u32::MAX;
    cfg.sensor_timeout_periods = 200;
    let stop = AtomicBool::new(false);
    println!("rig loop benchmark: {seconds} s at 200 Hz, lqr, virtual rig on udp://{addr}");
    let host = std::thread::Builder::new()
        .name("rig-host-loop".into())
        .spawn(move || {
            let mut policy = rig::policy_by_name("lqr").unwrap();
            let mut link = Link::new(Box::new(UdpTransport::connect(addr).unwrap()));
            rig::run_loop(&mut link, &model, policy.as_mut(), &cfg, None, &stop, &mut |_| {}).unwrap()
        })
        .unwrap();
    let rep = host.join().unwrap();
    let episodes = rig.join().unwrap().unwrap();
    rig_stop.store(true, Ordering::Relaxed);
    let ep = &episodes[0];
    println!("stop: {}", rep.reason());
    println!("cycles {}  frames {}  lost {}  resyncs {}  rig stalls {}", rep.cycles, rep.frames_received, rep.frames_lost, rep.resyncs, ep.stalls);
    println!("period error     {}", rep.period_error.summary());
    println!("command latency  {}", rep.compute.summary());
    let late = |s: &Samples, us: f64| s.us.iter().filter(|&&v| v > us).count();
    println!(
        "period error > 100 us: {} cycles, > 1 ms: {} cycles",
        late(&rep.period_error, 100.0),
        late(&rep.period_error, 1000.0)
    );
    println!("missed deadlines: {} (deadline: command out within {:.1} ms of the cycle's start)", rep.deadline_misses, HostConfig::new(1.0).deadline_s(&model) * 1e3);
    println!("max |theta| {:.4} rad, max |x| {:.4} m", rep.max_abs_theta_rad, rep.max_abs_x_m);
}
