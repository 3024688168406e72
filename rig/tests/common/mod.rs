//! Runs the host loop against an in-process virtual rig on loopback.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

use env_core::{Batch, Model, Profile, Scenario};
use rig::{HostConfig, RunReport};
use rig::{LogContents, LogWriter};
use rig::Policy;
use rig::{Link, Transport, UdpTransport};
use rig::{EpisodeRecord, VirtualRigConfig};

/// Real-time tests share two cores: one at a time.
static REAL_TIME: Mutex<()> = Mutex::new(());

pub fn serial() -> MutexGuard<'static, ()> {
    REAL_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

pub fn model() -> Model {
    Batch::new(Profile::report_rig(), Scenario::default(), 1, 0).unwrap().slot(0).model
}

pub fn temp_path(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cartpend-rig-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// A host config that rides out the stalls of a shared, non-real-time
/// machine (the tests check the safety stops, not this machine's timing).
pub fn tolerant(seconds: f64) -> HostConfig {
    let mut c = HostConfig::new(seconds);
    c.max_consecutive_misses = 1000;
    c.sensor_timeout_periods = 100;
    c
}

pub struct Outcome {
    pub report: RunReport,
    pub log: LogContents,
    pub rig: EpisodeRecord,
}

/// Serves `rig_cfg` on a loopback port, runs `policy` against it with
/// `host_cfg`, returns what both sides recorded. `stop` is the Ctrl-C flag.
pub fn run_with(
    rig_cfg: VirtualRigConfig,
    transport: Option<(Box<dyn Transport>, Box<dyn Transport>)>,
    policy: &mut dyn Policy,
    host_cfg: &HostConfig,
    name: &str,
    stop: Arc<AtomicBool>,
) -> Outcome {
    let mut rig_cfg = rig_cfg;
    rig_cfg.max_episodes = Some(1);
    rig_cfg.idle_timeout_s = Some(5.0);
    let (rig_side, host_side): (Box<dyn Transport>, Box<dyn Transport>) = match transport {
        Some(t) => t,
        None => {
            let server = UdpTransport::bind("127.0.0.1:0".parse().unwrap()).unwrap();
            let addr = server.local_addr();
            (Box::new(server), Box::new(UdpTransport::connect(addr).unwrap()))
        }
    };
    let rig_stop = Arc::new(AtomicBool::new(false));
    let rig = rig::spawn_virtual_rig(rig_cfg, rig_side, rig_stop.clone());
    let model = model();
    let path = temp_path(&format!("{name}.log"));
    let meta = rig::run_meta(&model, policy, "test", "report-rig", host_cfg);
    let mut writer = LogWriter::create(&path, &meta).unwrap();
    let mut link = Link::new(host_side);
    let report = rig::run_loop(&mut link, &model, policy, host_cfg, Some(&mut writer), &stop, &mut |_| {}).unwrap();
    writer.finish().unwrap();
    // The rig ends its episode a second after the host went quiet.
    let episodes = rig.join().unwrap().unwrap();
    rig_stop.store(true, Ordering::Relaxed);
    let log = rig::read_log(&path).unwrap();
    println!("{name}: {} after {} cycles; period error {}", report.reason(), report.cycles, report.period_error.summary());
    Outcome { report, log, rig: episodes.into_iter().next().expect("the rig served one episode") }
}

pub fn run(rig_cfg: VirtualRigConfig, policy: &mut dyn Policy, host_cfg: &HostConfig, name: &str) -> Outcome {
    run_with(rig_cfg, None, policy, host_cfg, name, Arc::new(AtomicBool::new(false)))
}

/// A policy for tests: a fixed command, or a closure.
pub struct FnPolicy<F: FnMut(&[f64; 4]) -> f64 + Send> {
    pub f: F,
    pub range_rad: f64,
}

impl<F: FnMut(&[f64; 4]) -> f64 + Send> Policy for FnPolicy<F> {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        (self.f)(obs)
    }
    fn name(&self) -> String {
        "test-policy".into()
    }
    fn operating_range_rad(&self) -> f64 {
        self.range_rad
    }
}

pub fn lqr() -> Box<dyn Policy> {
    rig::policy_by_name("lqr").unwrap()
}

/// Checks that hold after every safety stop: the last record is the stop
/// cycle, its command is zero with the motor disabled, every cycle up to it
/// is in the log, and once the rig latched the stop command it output zero.
pub fn assert_clean_stop(o: &Outcome) {
    use rig::flags;
    let cycles: Vec<_> = o.log.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    assert!(!cycles.is_empty());
    for (i, r) in cycles.iter().enumerate() {
        assert_eq!(r.cycle, i as u64, "cycle records are contiguous");
    }
    let last = cycles.last().unwrap();
    assert!(last.has(flags::STOP), "the last cycle is the stop cycle");
    assert!(std::ptr::eq(*last, o.log.records.last().unwrap()), "nothing after the stop cycle");
    assert_eq!(last.command, 0.0);
    assert_eq!(last.set_point_code, 0);
    assert_eq!(o.log.corrupt, 0);
    assert_eq!(o.log.torn_bytes, 0);
    assert_eq!(last.cycle + 1, o.report.cycles);
    // The stop command frames are the last three the host sent.
    let first_stop_seq = last.command_seq - 2;
    if let Some(t) = o.rig.latched_seq.iter().position(|&s| s >= first_stop_seq) {
        assert!(o.rig.latched_command[t..].iter().all(|&u| u == 0.0), "the rig's output is zero from tick {t} on");
    }
}

/// Runs a fault scenario until the stop is the expected one, at or after
/// `fault_at_s`. A shared machine can stall a loop for tens of ms; a run that
/// such a stall stopped before the fault was even injected is run again (at
/// most 3 times in all).
pub fn run_fault(
    make_rig: &dyn Fn() -> VirtualRigConfig,
    policy: &mut dyn Policy,
    host_cfg: &HostConfig,
    name: &str,
    fault_at_s: f64,
    stop: Option<Arc<AtomicBool>>,
) -> Outcome {
    let mut o = None;
    for attempt in 0..3 {
        let flag = stop.clone().unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
        let r = run_with(make_rig(), None, policy, host_cfg, &format!("{name}-{attempt}"), flag);
        let stop_t = r.log.records.last().map_or(0.0, |x| x.t_s);
        let spoiled = stop_t < fault_at_s && r.report.reason().is_safety_stop();
        o = Some(r);
        if !spoiled {
            break;
        }
        println!("{name}: attempt {attempt} stopped at {stop_t:.3} s, before the fault: machine stall, again");
    }
    o.unwrap()
}

/// What a run in virtual time gave: the loop's report, its log (encoded
/// and read back, CRCs and all), and the rig's episode with its true states.
pub struct SimOutcome {
    pub report: RunReport,
    pub log: LogContents,
    pub rig: EpisodeRecord,
    pub sim: rig::Sim,
}

/// Runs `policy` with `host_cfg` against the simulated rig `spec`, in
/// virtual time: no real clock is read, so the machine's load changes nothing.
pub fn run_sim(spec: &rig::SimSpec, policy: &mut dyn Policy, host_cfg: &HostConfig, stop: &AtomicBool) -> SimOutcome {
    let mut sim = rig::Sim::start(spec).unwrap_or_else(|e| panic!("{e}"));
    let model = model();
    let mut records: Vec<rig::Record> = Vec::new();
    let meta = rig::run_meta(&model, policy, "sim://", "report-rig", host_cfg);
    let report = rig::run_loop(&mut sim.host_link, &model, policy, host_cfg, Some(&mut records), stop, &mut |_| {}).unwrap_or_else(|e| panic!("{e}"));
    // The rig's watchdog and end of episode, with the host silent.
    sim.run_rig_for(0.1);
    let log = rig::parse_log(&rig::encode_log(&meta, &records)).unwrap();
    let rig = sim.rig_episodes().into_iter().next().expect("the rig served an episode");
    SimOutcome { report, log, rig, sim }
}

/// [`assert_clean_stop`] for a run in virtual time.
pub fn assert_clean_sim_stop(o: &SimOutcome) {
    assert_clean_stop(&Outcome { report: o.report.clone(), log: o.log.clone(), rig: o.rig.clone() });
}
