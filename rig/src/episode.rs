//! One episode on the rig: the start-up (if asked), then the log, then the
//! loop: the one sequence that `cartpend-rig deploy` ([`crate::deploy()`]) and
//! the step-wise session under `cartpend.RigEnv` ([`crate::session`]) both
//! run, so that they start, log and stop alike. What each side says about
//! it is its own business: the sequence reports [`Progress`] and leaves the
//! words to its caller.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use env_core::Model;

use crate::convert::Calibration;
use crate::error::{Error, Result};
use crate::host::config::HostConfig;
use crate::host::control_loop::run_loop;
use crate::host::record::run_meta;
use crate::host::report::{LiveStatus, RunReport};
use crate::host::stop::StopReason;
use crate::link::framed::Link;
use crate::log::claim::LogClaim;
use crate::live::feed::{LiveFeed, LiveTee};
use crate::log::writer::LogWriter;
use crate::policy::interface::Policy;
use crate::stage::Stage;
use crate::startup::config::StartupConfig;
use crate::startup::drive::run_startup;

/// What an episode runs.
#[derive(Debug, Clone)]
pub struct EpisodePlan {
    /// The host's model of the rig.
    pub model: Model,
    /// The rig's address, as the log names it.
    pub rig: String,
    /// The profile's name, for the log.
    pub profile_name: String,
    /// The loop's configuration; the start-up's calibration replaces its own.
    pub cfg: HostConfig,
    /// The start-up to run first (`None`: the loop starts on the first frame).
    pub startup: Option<StartupConfig>,
    pub log_path: PathBuf,
    /// The claim on `log_path`, taken before the link opened (`None`: the
    /// episode takes it when it opens the log).
    pub log_claim: Option<Arc<LogClaim>>,
}

/// What an episode tells as it goes.
#[derive(Debug)]
pub enum Progress<'a> {
    /// A start-up stage began, `at_s` after the start-up did.
    Stage { stage: Stage, at_s: f64 },
    /// The start-up found the rig's zero points.
    Calibrated(Calibration),
    /// The log is open and the loop starts.
    Running { policy: String, transport: String },
    /// The loop's live status line.
    Status(&'a LiveStatus),
}

/// A loop that ran: its report and the records its log holds.
#[derive(Debug, Clone)]
pub struct EpisodeRun {
    pub report: RunReport,
    pub log_records: u64,
}

/// How an episode went.
#[derive(Debug)]
pub struct EpisodeOutcome {
    /// The calibration the start-up found, kept even when a later step failed.
    pub calibration: Option<Calibration>,
    /// The run, or why there was none (start-up refused, log not created,
    /// rig silent) or why its log is incomplete.
    pub result: Result<EpisodeRun>,
}

/// Runs the episode over `link`: start-up, log, loop. `stop` ends it safely
/// at any point (Ctrl-C).
pub fn run_episode(
    link: &mut Link,
    plan: &EpisodePlan,
    policy: &mut dyn Policy,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress<'_>),
) -> EpisodeOutcome {
    run_episode_live(link, plan, policy, stop, progress, None)
}

/// [`run_episode`], with the loop's records offered to a live stream
/// beside the log (`deploy --live`): never waited on.
pub fn run_episode_live(
    link: &mut Link,
    plan: &EpisodePlan,
    policy: &mut dyn Policy,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress<'_>),
    live: Option<&mut LiveFeed>,
) -> EpisodeOutcome {
    let mut cfg = plan.cfg.clone();
    let mut calibration = None;
    if let Some(scfg) = &plan.startup {
        let clock = link.clock();
        let t0 = clock.now();
        let found = run_startup(link, &plan.model, scfg.clone(), stop, &mut |stage| {
            progress(Progress::Stage { stage, at_s: (clock.now() - t0).as_secs_f64() })
        });
        match found {
            Ok(cal) => {
                progress(Progress::Calibrated(cal));
                cfg.calibration = cal;
                calibration = Some(cal);
            }
            Err(e) => return EpisodeOutcome { calibration, result: Err(e.into()) },
        }
    }
    let result = log_and_loop(link, plan, &cfg, policy, stop, progress, live);
    EpisodeOutcome { calibration, result }
}

/// The log, then the loop with it (and with the live stream beside it).
fn log_and_loop(
    link: &mut Link,
    plan: &EpisodePlan,
    cfg: &HostConfig,
    policy: &mut dyn Policy,
    stop: &AtomicBool,
    progress: &mut dyn FnMut(Progress<'_>),
    live: Option<&mut LiveFeed>,
) -> Result<EpisodeRun> {
    let meta = run_meta(&plan.model, &*policy, &plan.rig, &plan.profile_name, cfg);
    let path = &plan.log_path;
    let created = match &plan.log_claim {
        Some(claim) => LogWriter::create_claimed(claim.clone(), &meta),
        None => LogWriter::create(path, &meta),
    };
    let mut log = created.map_err(|e| Error::io(format!("cannot create log {}", path.display()), e))?;
    progress(Progress::Running { policy: policy.name(), transport: link.transport.describe() });
    let on_status = &mut |st: &LiveStatus| progress(Progress::Status(st));
    let report = match live {
        Some(feed) => {
            feed.start(&meta);
            let mut tee = LiveTee { log: &mut log, live: feed };
            run_loop(link, &plan.model, policy, cfg, Some(&mut tee), stop, on_status)
        }
        None => run_loop(link, &plan.model, policy, cfg, Some(&mut log), stop, on_status),
    };
    let (log_records, written) = log.finish_counted();
    let report = report?;
    match written {
        Ok(_) => {}
        // The loop stopped on it, safely; the report says why.
        Err(_) if matches!(report.reason(), StopReason::LogFailed(_)) => {}
        Err(e) => return Err(Error::io(format!("log {}", path.display()), e)),
    }
    Ok(EpisodeRun { report, log_records })
}
