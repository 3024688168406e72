//! One deployment: connect, optionally run the start-up sequence, run the
//! 200 Hz loop on its own thread with a log, and report. The `cartpend-rig`
//! binary and the Python bindings (`cartpend deploy` with a Python policy)
//! both call [`deploy`], so they behave the same; the sequence itself is
//! [`crate::episode`]'s, shared with the step-wise session.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use env_core::Model;

use crate::address::RigAddress;
use crate::episode::{run_episode_live, EpisodePlan, Progress};
use crate::error::{Error, Result};
use crate::host::config::{check_range, HostConfig};
use crate::host::record::run_meta;
use crate::host::report::RunReport;
use crate::link::framed::Link;
use crate::link::key::default_key_path;
use crate::log::claim::LogClaim;
use crate::live::server::{LiveOptions, LiveServer, LiveStats};
use crate::log::output::check_log_target;
use crate::model::{deployable_model, load_profile};
use crate::policy::interface::Policy;
use crate::startup::config::{Homing, StartupConfig};

/// What a deployment needs besides the policy.
#[derive(Debug, Clone)]
pub struct DeployOptions {
    /// `udp://HOST:PORT` or `serial:///dev/ttyACM0[?baud=N]`.
    pub rig: String,
    /// Built-in profile name or TOML path: raw scales and limits come from it.
    pub profile: String,
    pub seconds: f64,
    pub log: PathBuf,
    /// Live status interval, s (0: quiet).
    pub status_every_s: f64,
    pub sensor_timeout_periods: u32,
    pub max_misses: u32,
    pub rt_priority: i32,
    /// Run the start-up sequence first.
    pub startup: bool,
    /// How the start-up finds the encoder zero.
    pub homing: Homing,
    /// The encoder count at the track centre, when not homed
    /// (`Homing::Configured`, or no start-up).
    pub encoder_zero_counts: i64,
    /// The session key's file (`None`: the default key file).
    pub key: Option<PathBuf>,
    /// An unsigned link (a rig on a private cable, started `--unsigned`).
    pub unsigned: bool,
    /// Files the run reads besides the profile and the key (the policy
    /// file): the log may be none of them.
    pub inputs: Vec<PathBuf>,
    /// Stream the run live to Foxglove from a WebSocket server at this
    /// `ADDR:PORT` (`--live`; `None`: no stream).
    pub live: Option<String>,
    /// How the live stream queues and ends.
    pub live_options: LiveOptions,
}

impl DeployOptions {
    pub fn new(rig: &str, seconds: f64, log: PathBuf) -> Self {
        let d = HostConfig::new(seconds);
        DeployOptions {
            rig: rig.to_string(),
            profile: "report-rig".into(),
            seconds,
            log,
            status_every_s: 0.5,
            sensor_timeout_periods: d.sensor_timeout_periods,
            max_misses: d.max_consecutive_misses,
            rt_priority: d.realtime_priority,
            startup: false,
            homing: Homing::Switches,
            encoder_zero_counts: 0,
            key: None,
            unsigned: false,
            inputs: Vec::new(),
            live: None,
            live_options: LiveOptions::default(),
        }
    }
}

/// A finished deployment: the loop's report, how many log records it
/// wrote, and what the live stream sent.
pub struct Deployment {
    pub report: RunReport,
    pub log_records: u64,
    pub live: Option<LiveStats>,
}

/// The loop's configuration for a deployment on `model`'s rig: its soft
/// limit (not the report rig's 0.5 m), the options' timeouts.
pub fn host_config(opts: &DeployOptions, model: &Model) -> HostConfig {
    let mut cfg = HostConfig::for_model(model, opts.seconds);
    cfg.status_interval_s = opts.status_every_s;
    cfg.sensor_timeout_periods = opts.sensor_timeout_periods;
    cfg.max_consecutive_misses = opts.max_misses;
    cfg.realtime_priority = opts.rt_priority;
    cfg.calibration.encoder_zero_counts = opts.encoder_zero_counts;
    cfg
}

/// The files a deployment reads: the log must not overwrite one.
fn run_inputs(opts: &DeployOptions) -> Vec<PathBuf> {
    let mut inputs = opts.inputs.clone();
    inputs.push(PathBuf::from(&opts.profile)); // a built-in name is no file, and matches none
    inputs.push(opts.key.clone().unwrap_or_else(default_key_path));
    inputs
}

/// Runs `policy` on the rig; `say` receives the progress lines (start-up
/// stages, live status). `stop` ends the run safely when set (Ctrl-C).
pub fn deploy(opts: &DeployOptions, mut policy: Box<dyn Policy>, stop: Arc<AtomicBool>, say: &(dyn Fn(&str) + Sync)) -> Result<Deployment> {
    let profile = load_profile(&opts.profile)?;
    let model = deployable_model(&profile)?;
    let cfg = host_config(opts, &model);
    cfg.validate(&model)?;
    check_range(policy.operating_range_rad())?;
    let addr: RigAddress = opts.rig.parse()?;
    let inputs = run_inputs(opts);
    check_log_target("--log", &opts.log, &inputs.iter().map(PathBuf::as_path).collect::<Vec<&Path>>())?;
    // Before the link opens: a second run on this log is refused before it drives the rig.
    let log_claim = Arc::new(LogClaim::take("--log", &opts.log)?);
    let mut live = start_live(opts, &model, &*policy, &profile.name, &cfg, say)?;
    let (mut link, security): (Link, String) = addr.connect(opts.key.as_deref(), opts.unsigned)?;
    say(&security);
    let startup = opts.startup.then(|| StartupConfig {
        in_range_rad: Some(0.2 * policy.operating_range_rad()),
        homing: opts.homing,
        encoder_zero_counts: opts.encoder_zero_counts,
        ..Default::default()
    });
    let plan = EpisodePlan { model, rig: opts.rig.clone(), profile_name: profile.name.clone(), cfg, startup, log_path: opts.log.clone(), log_claim: Some(log_claim) };
    let mut tell = |p: Progress<'_>| say(&progress_line(opts, &p));
    // The episode runs on a thread of its own: the loop's.
    let outcome = std::thread::scope(|s| {
        std::thread::Builder::new()
            .name("rig-host-loop".into())
            .spawn_scoped(s, || run_episode_live(&mut link, &plan, policy.as_mut(), &stop, &mut tell, live.as_mut().map(LiveServer::feed)))
            .map_err(|e| Error::System(e.to_string()))?
            .join()
            .map_err(|_| Error::System("the host loop panicked".into()))
    })?;
    let live = live.map(|l| {
        let how = match &outcome.result {
            Ok(run) => run.report.reason().to_string(),
            Err(e) => format!("the run failed: {e}"),
        };
        l.finish(&how)
    });
    let run = outcome.result?;
    Ok(Deployment { report: run.report, log_records: run.log_records, live })
}

/// The live stream `--live` asks for, listening before the rig is
/// connected (a port in use stops the deployment before anything moves).
fn start_live(opts: &DeployOptions, model: &Model, policy: &dyn Policy, profile: &str, cfg: &HostConfig, say: &(dyn Fn(&str) + Sync)) -> Result<Option<LiveServer>> {
    let Some(addr) = &opts.live else { return Ok(None) };
    let meta = run_meta(model, policy, &opts.rig, profile, cfg);
    let server = LiveServer::start("--live", addr, &meta, &opts.live_options)?;
    say(&format!("live: Foxglove WebSocket server on {} (Foxglove: Open connection > Foxglove WebSocket)", server.url()));
    Ok(Some(server))
}

/// A progress line for people.
fn progress_line(opts: &DeployOptions, p: &Progress<'_>) -> String {
    match p {
        Progress::Stage { stage, at_s } => format!("start-up {at_s:6.2} s: {stage:?}: {}", stage.describe()),
        Progress::Calibrated(cal) => {
            format!("calibration: encoder zero {} counts, angle offset {:+.4} rad", cal.encoder_zero_counts, cal.angle_offset_rad)
        }
        Progress::Running { policy, transport } => {
            format!("deploying {policy} on {transport} for {} s, log {}", opts.seconds, opts.log.display())
        }
        Progress::Status(st) => st.to_string(),
    }
}

/// The closing lines of a deployment, for people.
pub fn summary(d: &Deployment) -> Vec<String> {
    let rep = &d.report;
    vec![
        format!("{}", rep.reason()),
        format!(
            "cycles {}, frames received {}, lost {}, malformed {}, log records {}",
            rep.cycles, rep.frames_received, rep.frames_lost, rep.bad_frames, d.log_records
        ),
        format!("period error: {}", rep.period_error.summary()),
        format!("command latency: {}", rep.compute.summary()),
        format!("deadline misses: {}, command round trip max {:.1} ms (from the rig's echo)", rep.deadline_misses, rep.max_round_trip_us * 1e-3),
        format!("max |x| {:.3} m, max |theta| {:.3} rad", rep.max_abs_x_m, rep.max_abs_theta_rad),
    ]
    .into_iter()
    .chain(d.live.map(|l| l.to_string()))
    .collect()
}
