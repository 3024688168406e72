//! What a step-wise session needs: the rig, the episode's length and range,
//! how each episode's start is prepared, the loop's configuration.

use std::path::PathBuf;

use crate::error::{Error, Result};
use crate::host::config::HostConfig;
use crate::policy::controllers::LQR_RANGE_RAD;
use crate::startup::config::StartupConfig;

/// How an episode's start is prepared.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartupMode {
    /// The whole start-up sequence on the first episode (sensor and sign
    /// checks, centring, rest, re-zero), quick resets afterwards.
    Full,
    /// Quick resets only (centre, then in range or at rest), starting from
    /// the configured calibration: for a rig already checked and zeroed.
    Quick,
    /// No start-up at all: the loop starts on the first frame (the
    /// pendulum must already be within the operating range).
    None,
}

impl std::str::FromStr for StartupMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "full" => Ok(StartupMode::Full),
            "quick" => Ok(StartupMode::Quick),
            "none" => Ok(StartupMode::None),
            _ => Err(Error::config("startup", format!("must be \"full\", \"quick\" or \"none\", got {s:?}"))),
        }
    }
}

/// What a session needs besides the rig's model.
#[derive(Debug, Clone)]
pub struct SessionOptions {
    /// `udp://HOST:PORT` or `serial:///dev/ttyACM0[?baud=N]`.
    pub rig: String,
    /// Name written into the logs (the profile the raw scales come from).
    pub profile_name: String,
    /// The policy's name, for the logs.
    pub policy_name: String,
    /// Episode length, s: the run ends `Completed` after this long.
    pub episode_s: f64,
    /// The run stops when |theta| passes this, rad (`f64::INFINITY`: never).
    pub range_rad: f64,
    /// Balancing: at a reset, wait until |theta| is within this (a person
    /// brings the pendulum up). `None` (swing-up): wait until it hangs at rest.
    pub in_range_rad: Option<f64>,
    pub startup: StartupMode,
    /// Longest wait for the caller's command in each cycle, s.
    pub action_timeout_s: f64,
    /// Episode logs go here as `episode-NNNN.log`.
    pub log_dir: PathBuf,
    pub host: HostConfig,
    pub startup_config: StartupConfig,
    /// The session key's file (`None`: the default key file).
    pub key: Option<PathBuf>,
    /// An unsigned link (a rig on a private cable, started `--unsigned`).
    pub unsigned: bool,
}

impl SessionOptions {
    pub fn new(rig: &str, episode_s: f64, log_dir: PathBuf) -> Self {
        let mut host = HostConfig::new(episode_s);
        host.status_interval_s = 0.0;
        SessionOptions {
            rig: rig.to_string(),
            profile_name: "report-rig".into(),
            policy_name: "external (rig session)".into(),
            episode_s,
            range_rad: LQR_RANGE_RAD,
            in_range_rad: Some(0.1),
            startup: StartupMode::Full,
            action_timeout_s: 0.002,
            log_dir,
            host,
            startup_config: StartupConfig::default(),
            key: None,
            unsigned: false,
        }
    }
}
