//! Does `deploy --live` touch the loop's timing? (issue 35, part 4)
//!
//! The host loop against the virtual rig on loopback at 200 Hz, lqr, with
//! its log written as `deploy` writes it, run without and with the live
//! stream (the Foxglove WebSocket server, and a client subscribed to every
//! channel draining it on a thread of its own) in the same run, in
//! alternating rounds so that both see the same machine. Prints each
//! condition's command latency (wake-up to command sent) and period error
//! (p50 / p99 / max), missed deadlines, the with/without ratios, the
//! stream's records sent and dropped, and `uptime`'s load before and after.
//!
//! `cargo bench -p rig --bench live_stream`; RIG_BENCH_SECONDS sets each
//! round's length (default 15 s), RIG_BENCH_ROUNDS the rounds (default 2).

#[path = "../tests/common/foxglove_client.rs"]
mod foxglove_client;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use env_core::{Batch, Model, Profile, Scenario};
use rig::{HostConfig, Link, LiveOptions, LiveServer, LiveTee, LogWriter, RealClock, RecordSink, Role, RunReport, Samples, Security, UdpTransport, VirtualRigConfig};

fn uptime() -> String {
    let out = std::process::Command::new("uptime").output().map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    out.unwrap_or_else(|e| format!("uptime: {e}"))
}

/// What one round with the stream saw on the client's side.
#[derive(Default)]
struct Watched {
    messages: u64,
    sent: u64,
    dropped: u64,
}

/// One round of `seconds`: the rig on loopback, the loop with its log
/// (and with the stream beside it when `live`).
fn round(model: &Model, profile: &Profile, seconds: f64, live: bool, watched: &mut Watched) -> RunReport {
    let mut rig_cfg = VirtualRigConfig::new(profile.clone());
    rig_cfg.max_episodes = Some(1);
    rig_cfg.idle_timeout_s = Some(5.0);
    rig_cfg.security = Security::Unsigned;
    let rig::Loopback { addr, stop: rig_stop, thread: rig } = rig::spawn_loopback(rig_cfg).unwrap();
    let mut cfg = HostConfig::new(seconds);
    // Measure, do not stop: report every miss instead.
    cfg.max_consecutive_misses = 100_000;
    cfg.sensor_timeout_periods = 200;
    let policy = rig::policy_by_name("lqr").unwrap();
    let meta = rig::run_meta(model, policy.as_ref(), &format!("udp://{addr}"), "report-rig", &cfg);
    let log_path = std::env::temp_dir().join(format!("cartpend-live-bench-{}-{live}.log", std::process::id()));
    let _ = std::fs::remove_file(&log_path);
    let mut log = LogWriter::create(&log_path, &meta).unwrap();
    let mut server = live.then(|| LiveServer::start("--live", "127.0.0.1:0", &meta, &LiveOptions::default()).unwrap());
    let client = server.as_ref().map(|s| {
        let mut c = foxglove_client::Client::connect(&s.url());
        c.subscribe_all();
        std::thread::spawn(move || {
            let mut n = 0u64;
            while let Some(m) = c.next() {
                n += 1;
                if m.topic == rig::TOPIC_EVENTS && m.body["message"].as_str().is_some_and(|s| s.starts_with(rig::LIVE_END)) {
                    break;
                }
            }
            c.close();
            n
        })
    });
    let rep = std::thread::scope(|s| {
        let model = *model;
        let (log, server) = (&mut log, &mut server);
        std::thread::Builder::new()
            .name("rig-host-loop".into())
            .spawn_scoped(s, move || {
                let stop = AtomicBool::new(false);
                let mut policy = policy;
                let t = Box::new(UdpTransport::connect(addr).unwrap());
                let mut link = Link::secured(t, RealClock::new(), Security::Unsigned, Role::Host);
                let sink: &mut dyn RecordSink = log;
                match server.as_mut() {
                    Some(srv) => {
                        let feed = srv.feed();
                        feed.start(&meta);
                        rig::run_loop(&mut link, &model, policy.as_mut(), &cfg, Some(&mut LiveTee { log: sink, live: feed }), &stop, &mut |_| {})
                    }
                    None => rig::run_loop(&mut link, &model, policy.as_mut(), &cfg, Some(sink), &stop, &mut |_| {}),
                }
                .unwrap()
            })
            .unwrap()
            .join()
            .unwrap()
    });
    let _ = log.finish_counted();
    let _ = std::fs::remove_file(&log_path);
    if let Some(s) = server {
        let st = s.finish(&rep.reason().to_string());
        watched.sent += st.records_sent;
        watched.dropped += st.records_dropped;
    }
    if let Some(c) = client {
        watched.messages += c.join().unwrap();
    }
    let _ = rig.join().unwrap();
    rig_stop.store(true, Ordering::Relaxed);
    rep
}

/// The rounds' samples and misses of one condition, pooled.
#[derive(Default)]
struct Pooled {
    compute: Samples,
    period: Samples,
    misses: u64,
    cycles: u64,
}

impl Pooled {
    fn add(&mut self, r: &RunReport) {
        self.compute.us.extend_from_slice(&r.compute.us);
        self.period.us.extend_from_slice(&r.period_error.us);
        self.misses += r.deadline_misses;
        self.cycles += r.cycles;
    }

    fn print(&self, name: &str) {
        println!("{name}: command latency  {}", self.compute.summary());
        println!("{name}: period error     {}", self.period.summary());
        println!("{name}: missed deadlines {} of {} cycles; period error > 1 ms: {} cycles", self.misses, self.cycles, self.period.count_above(1000.0));
    }
}

fn main() {
    let seconds: f64 = std::env::var("RIG_BENCH_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(15.0);
    let rounds: usize = std::env::var("RIG_BENCH_ROUNDS").ok().and_then(|s| s.parse().ok()).unwrap_or(2);
    let profile = Profile::report_rig();
    let model = Batch::new(profile.clone(), Scenario::default(), 1, 0).unwrap().slot(0).model;
    println!("live stream benchmark: {rounds} x ({seconds} s without, {seconds} s with the live stream and a client draining it), 200 Hz, lqr, log written, virtual rig on loopback");
    println!("load before: {}", uptime());
    let (mut without, mut with, mut watched) = (Pooled::default(), Pooled::default(), Watched::default());
    for i in 0..rounds {
        // Alternate which goes first, so neither always follows the other.
        for live in if i % 2 == 0 { [false, true] } else { [true, false] } {
            let r = round(&model, &profile, seconds, live, &mut watched);
            println!("  round {} {}: {}; cycles {}, misses {}", i + 1, if live { "with   " } else { "without" }, r.reason(), r.cycles, r.deadline_misses);
            if live { with.add(&r) } else { without.add(&r) }
            std::thread::sleep(Duration::from_millis(200));
        }
    }
    println!("load after:  {}", uptime());
    without.print("without");
    with.print("with   ");
    let (a, b) = (without.compute.summary(), with.compute.summary());
    let (pa, pb) = (without.period.summary(), with.period.summary());
    println!(
        "with/without: command latency p50 {:.2}x ({:.1} / {:.1} us), p99 {:.2}x ({:.1} / {:.1} us); period error p50 {:.2}x, p99 {:.2}x; misses {} / {}",
        b.p50 / a.p50, b.p50, a.p50, b.p99 / a.p99, b.p99, a.p99, pb.p50 / pa.p50, pb.p99 / pa.p99, with.misses, without.misses
    );
    println!("live stream: {} records sent, {} dropped by the loop's queue; the client received {} messages", watched.sent, watched.dropped, watched.messages);
}
