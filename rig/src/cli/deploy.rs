//! `cartpend-rig deploy`: a policy on a rig at 200 Hz, with live status and the log.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::Args;

use crate::deploy::{deploy, summary, DeployOptions};
use crate::error::{Error, Result};
use crate::live::server::LiveOptions;
use crate::policy::controllers::policy_by_name;
use crate::policy::interface::Policy;
use crate::policy::mlp::MlpPolicy;
use crate::policy::wrappers::{Tracking, WithRange};
use crate::timing::say_stdout;
use super::keys::KeyArgs;
use super::stop_signals::stop_on_more_signals;

#[derive(Args)]
pub(crate) struct DeployArgs {
    /// `lqr` (the report's best LQR), a Table 7 case name, or POLICY.json
    /// written by `cartpend export` (an SB3 MLP, evaluated in Rust).
    #[arg(long, default_value = "lqr")]
    policy: String,
    /// udp://HOST:PORT or serial:///dev/ttyACM0[?baud=N].
    #[arg(long)]
    rig: String,
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Write the run log here.
    #[arg(long)]
    log: PathBuf,
    /// Rig profile the raw scales and limits come from.
    #[arg(long, default_value = "report-rig")]
    profile: String,
    /// Stop when |theta| passes this (rad; default: the policy's range).
    #[arg(long)]
    angle_range: Option<f64>,
    /// Balance about a cart set-point moving as AMPLITUDE_M sin(2 pi t /
    /// PERIOD_S), ramped in over the first period (amplitude up to 0.3 m,
    /// period from 1 s), e.g. 0.15,1.5:
    /// the pendulum then swings fast enough for `cartpend sysid` to see
    /// pivot damping in the log. For `lqr` and the Table 7 cases (an
    /// exported Track policy has its own reference).
    #[arg(long, value_name = "AMPLITUDE_M,PERIOD_S")]
    track_sine: Option<String>,
    /// Live status interval, s (0: quiet).
    #[arg(long, default_value_t = 0.5)]
    status_every: f64,
    /// Stop when no sensor frame came for this many periods.
    #[arg(long, default_value_t = 3)]
    sensor_timeout_periods: u32,
    /// Stop when more deadlines than this are missed in a row.
    #[arg(long, default_value_t = 5)]
    max_misses: u32,
    /// SCHED_FIFO priority of the loop thread (0: normal scheduling).
    #[arg(long, default_value_t = 80)]
    rt_priority: i32,
    /// Run the start-up sequence first (sensor and sign checks, homing to
    /// the soft-limit switches, centring, rest, re-zero of the angle, wait
    /// until the pendulum is held in range).
    #[arg(long)]
    startup: bool,
    /// How the start-up finds the encoder zero: `switches` (drive to both
    /// soft-limit switches, zero midway) or `configured` (--encoder-zero).
    #[arg(long, default_value = "switches", value_parser = ["switches", "configured"])]
    homing: String,
    /// The encoder count at the track centre, used without homing.
    #[arg(long, default_value_t = 0, value_name = "COUNTS", allow_negative_numbers = true)]
    encoder_zero: i64,
    /// Stream the run live to Foxglove: a WebSocket server at ADDR:PORT
    /// (127.0.0.1:8765 this machine only, 0.0.0.0:8765 every interface),
    /// on the channels and schemas of `log export --mcap`. Read-only; the
    /// loop never waits on it (a stream that falls behind drops records).
    #[arg(long, value_name = "ADDR:PORT")]
    live: Option<String>,
    /// Signed with --key (or the default key file), or --unsigned.
    #[command(flatten)]
    keys: KeyArgs,
}

/// `policy` tracking the sine of `--track-sine AMPLITUDE_M,PERIOD_S`.
fn tracking(policy: Box<dyn Policy>, spec: &str) -> Result<Box<dyn Policy>> {
    let field = "--track-sine";
    let parse = |s: &str| s.trim().parse::<f64>().map_err(|e| Error::config(field, format!("expected AMPLITUDE_M,PERIOD_S (e.g. 0.15,1.5): `{s}`: {e}")));
    let (amplitude, period) = spec.split_once(',').ok_or_else(|| Error::config(field, format!("expected AMPLITUDE_M,PERIOD_S (e.g. 0.15,1.5), got `{spec}`")))?;
    Ok(Box::new(Tracking::new(policy, field, parse(amplitude)?, parse(period)?)?))
}

pub(crate) fn deploy_cmd(a: DeployArgs) -> Result<bool> {
    if a.track_sine.is_some() && a.policy.ends_with(".json") {
        return Err(Error::config("--track-sine", "is for lqr and the Table 7 cases; an exported policy tracks its own reference"));
    }
    let mut policy: Box<dyn Policy> = if a.policy.ends_with(".json") {
        Box::new(MlpPolicy::for_rig(std::path::Path::new(&a.policy), &a.profile)?)
    } else {
        policy_by_name(&a.policy)?
    };
    if let Some(spec) = &a.track_sine {
        policy = tracking(policy, spec)?;
    }
    if let Some(r) = a.angle_range {
        policy = Box::new(WithRange::checked(policy, "--angle-range", r)?);
    }
    let opts = DeployOptions {
        rig: a.rig,
        profile: a.profile,
        seconds: a.seconds,
        log: a.log,
        status_every_s: a.status_every,
        sensor_timeout_periods: a.sensor_timeout_periods,
        max_misses: a.max_misses,
        rt_priority: a.rt_priority,
        startup: a.startup,
        homing: a.homing.parse()?,
        encoder_zero_counts: a.encoder_zero,
        key: a.keys.key,
        unsigned: a.keys.unsigned,
        inputs: if a.policy.ends_with(".json") { vec![PathBuf::from(&a.policy)] } else { Vec::new() },
        live: a.live,
        live_options: LiveOptions::default(),
    };
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)).map_err(|e| Error::System(e.to_string()))?;
    stop_on_more_signals(&stop)?;
    let d = deploy(&opts, policy, stop, &say_stdout)?;
    for line in summary(&d) {
        say_stdout(&line);
    }
    Ok(!d.report.reason().is_safety_stop())
}
