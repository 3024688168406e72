//! A fixed set of runs in virtual time, written out so that two versions of
//! the crate can be compared byte for byte: the step-wise session's episode
//! logs (full start-up, quick resets, a caller that stops answering) and
//! 200 seeded host-loop runs against faulted simulated rigs (their records
//! as the log encodes them, and their reports). `cartpend-rig deploy
//! --rig sim://...` covers the deployment path from the command line.
//!
//! `cargo run --release -p rig --example golden_runs -- OUT_DIR`, then
//! `sha256sum OUT_DIR/*` on each version. Issue 37's restructuring of the
//! crate was checked this way (rig/README.md, "Behaviour kept").

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use env_core::{Batch, Profile, Scenario};
use rig::{HostConfig, RunReport};
use rig::Record;
use rig::{Event, Session, SessionOptions, StartupMode};
use rig::{Sim, SimSpec};
use rig::Dice;

fn report_line(r: &RunReport) -> String {
    format!(
        "{} | cycles {} frames {} lost {} bad {} misses {} resyncs {} watchdog {} max|x| {:e} max|th| {:e} last10 {:e} obs {:?} | err {} | compute {}",
        r.reason(), r.cycles, r.frames_received, r.frames_lost, r.bad_frames, r.deadline_misses, r.resyncs,
        r.rig_watchdog_frames, r.max_abs_x_m, r.max_abs_theta_rad, r.max_abs_x_last_10s_m, r.final_obs,
        r.period_error.summary(), r.compute.summary()
    )
}

/// Episodes of a session, each answered by the LQR for `answer_for` cycles
/// (then the caller goes silent); the episode logs land in `dir`.
fn session(out: &Path, name: &str, url: &str, mode: StartupMode, episodes: usize, answer_for: &[u64], summary: &mut String) {
    let model = Batch::new(Profile::report_rig(), Scenario::default(), 1, 0).unwrap().slot(0).model;
    let dir: PathBuf = out.join(name);
    let mut o = SessionOptions::new(url, 2.0, dir.clone());
    o.startup = mode;
    o.in_range_rad = Some(0.1);
    let mut s = Session::open(model, o).unwrap();
    let mut lqr = rig::policy_by_name("lqr").unwrap();
    for e in 0..episodes {
        s.start_episode().unwrap();
        let limit = answer_for.get(e).copied().unwrap_or(u64::MAX);
        let mut stages = Vec::new();
        loop {
            match s.next_event(Duration::from_secs(60)).unwrap().expect("an event") {
                Event::Stage(st) => stages.push(format!("{st:?}")),
                Event::Observation { obs, cycle, .. } => {
                    if cycle < limit {
                        s.act_after(lqr.act(&obs), 0.0004).unwrap();
                    }
                }
                Event::Ended { report, log_path, log_records } => {
                    writeln!(summary, "{name} episode {e}: {} records {log_records} stages {stages:?} cal {:?}\n  {}", log_path.file_name().unwrap().to_string_lossy(), s.calibration(), report_line(&report)).unwrap();
                    break;
                }
                Event::Failed(m) => {
                    writeln!(summary, "{name} episode {e}: failed: {m}").unwrap();
                    break;
                }
            }
        }
    }
}

/// A seeded fault schedule as a `sim://` query.
fn schedule(seed: u64) -> (String, f64) {
    let mut d = Dice(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xBADC0DE);
    let mut u = || d.next_f64();
    let seconds = 0.5 + 1.5 * u();
    let mut q = format!("seed={seed}&initial={},0,{},0", 0.2 * (u() - 0.5), 0.3 * (u() - 0.5));
    let keys = [
        ("loss", 0.1), ("jitter", 0.004), ("link_loss", 0.1), ("link_duplicate", 0.2), ("link_jitter", 0.006),
        ("link_corrupt", 0.05), ("link_delay", 0.004),
    ];
    for (k, scale) in keys {
        if u() < 0.3 {
            write!(q, "&{k}={}", scale * u()).unwrap();
        }
    }
    for k in ["spike_at", "disconnect_at", "silence_at", "malformed_at"] {
        if u() < 0.1 {
            write!(q, "&{k}={}", seconds * u()).unwrap();
        }
    }
    if u() < 0.1 {
        write!(q, "&link_cut={},{}", seconds * u(), 0.05 * u()).unwrap();
    }
    for _ in 0..(u() * 4.0) as usize {
        write!(q, "&stall={},{}", seconds * u(), 1e-4 + 0.05 * u()).unwrap();
    }
    (q, seconds)
}

fn harness(out: &Path, seeds: u64, summary: &mut String) {
    let model = Batch::new(Profile::report_rig(), Scenario::default(), 1, 0).unwrap().slot(0).model;
    let mut all = Vec::new();
    for seed in 0..seeds {
        let (q, seconds) = schedule(seed);
        let spec: SimSpec = q.parse().unwrap();
        let mut sim = Sim::start(&spec).unwrap();
        let mut p = rig::policy_by_name("lqr").unwrap();
        let cfg = HostConfig::new(seconds);
        let mut recs: Vec<Record> = Vec::new();
        let rep = rig::run_loop(&mut sim.host_link, &model, p.as_mut(), &cfg, Some(&mut recs), &AtomicBool::new(false), &mut |_| {}).unwrap();
        sim.run_rig_for(0.05);
        let meta = rig::run_meta(&model, p.as_ref(), "sim://", "report-rig", &cfg);
        all.extend(rig::encode_log(&meta, &recs));
        let ep = sim.rig_episodes();
        let rig = ep.first().map(|e| (e.ticks, e.commands_received, e.bad_frames_received, e.watchdog_ticks, e.latched_seq.iter().map(|&s| s as u64).sum::<u64>()));
        writeln!(summary, "seed {seed} {q}\n  {}\n  rig {rig:?}", report_line(&rep)).unwrap();
    }
    std::fs::write(out.join("harness-records.bin"), all).unwrap();
}

fn main() {
    let out = PathBuf::from(std::env::args().nth(1).expect("usage: golden_runs OUT_DIR"));
    std::fs::create_dir_all(&out).unwrap();
    let mut summary = String::new();
    session(&out, "session-quick", "sim://?initial=0,0,0.05,0&assist=0.5", StartupMode::Quick, 3, &[], &mut summary);
    session(&out, "session-none-silent", "sim://?initial=0,0,0.05,0&assist=0.5&seed=4&loss=0.02", StartupMode::None, 2, &[150], &mut summary);
    session(
        &out,
        "session-full",
        "sim://?initial=0.05,0,3.14159,0&assist=12&encoder_offset=1234&on=pivot_damping&set=effects.pivot_damping.pivot_damping_n_m_s_per_rad:0.1&on=angle_offset",
        StartupMode::Full,
        2,
        &[],
        &mut summary,
    );
    harness(&out, 200, &mut summary);
    std::fs::write(out.join("summary.txt"), summary).unwrap();
}
