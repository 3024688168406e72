//! One deployment: connect, optionally run the start-up sequence, run the
//! 200 Hz loop on its own thread with a log, and report. The `cartpend-rig`
//! binary and the Python bindings (`cartpend deploy` with a Python policy)
//! both call [`deploy`], so they behave the same.

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use env_core::{Model, Profile};

use crate::host::{self, HostConfig, RunReport};
use crate::policy::Policy;
use crate::startup::Homing;
use crate::transport::{Link, RigAddress};
use crate::Error;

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
        }
    }
}

/// A finished deployment: the loop's report and how many log records it wrote.
pub struct Deployment {
    pub report: RunReport,
    pub log_records: u64,
}

/// Loads a profile by built-in name or `.toml` path.
pub fn load_profile(name: &str) -> crate::Result<Profile> {
    if name.ends_with(".toml") {
        Ok(Profile::from_path(std::path::Path::new(name))?)
    } else {
        Ok(Profile::builtin(name)?)
    }
}

/// The host's model of the rig: the profile's nominal values. Never a
/// draw of its `[randomize]` table: that is for training, and the host's
/// encoder scale, amplifier limit and period must be the rig's.
pub fn rig_model(profile: &Profile) -> crate::Result<Model> {
    Ok(Model::from_profile(profile)?)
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

/// Runs `policy` on the rig; `say` receives the progress lines (start-up
/// stages, live status). `stop` ends the run safely when set (Ctrl-C).
pub fn deploy(
    opts: &DeployOptions,
    mut policy: Box<dyn Policy>,
    stop: Arc<AtomicBool>,
    say: &(dyn Fn(&str) + Sync),
) -> crate::Result<Deployment> {
    let profile = load_profile(&opts.profile)?;
    let model = rig_model(&profile)?;
    let mut cfg = host_config(opts, &model);
    cfg.validate(&model)?;
    crate::host::check_range(policy.operating_range_rad())?;
    let addr: RigAddress = opts.rig.parse()?;
    let mut link: Link = addr.connect()?;
    if opts.startup {
        let range = policy.operating_range_rad();
        let scfg = crate::startup::StartupConfig {
            in_range_rad: Some(0.2 * range),
            homing: opts.homing,
            encoder_zero_counts: opts.encoder_zero_counts,
            ..Default::default()
        };
        let clock = link.clock();
        let t0 = clock.now();
        let cal = crate::startup::run(&mut link, &model, scfg, &stop, &mut |st| {
            say(&format!("start-up {:6.2} s: {st:?}: {}", (clock.now() - t0).as_secs_f64(), st.describe()))
        })?;
        say(&format!("calibration: encoder zero {} counts, angle offset {:+.4} rad", cal.encoder_zero_counts, cal.angle_offset_rad));
        cfg.calibration = cal;
    }
    let meta = host::run_meta(&model, policy.as_ref(), &opts.rig, &profile.name, &cfg);
    let mut log = crate::log::LogWriter::create(&opts.log, &meta)
        .map_err(|e| Error::io(format!("cannot create log {}", opts.log.display()), e))?;
    say(&format!("deploying {} on {} for {} s, log {}", policy.name(), link.transport.describe(), opts.seconds, opts.log.display()));
    // The loop runs on a thread of its own.
    let (rep, written) = std::thread::scope(|s| {
        std::thread::Builder::new()
            .name("rig-host-loop".into())
            .spawn_scoped(s, || {
                let r = host::run(&mut link, &model, policy.as_mut(), &cfg, Some(&mut log), &stop, &mut |st| say(&st.to_string()));
                let written = log.finish();
                (r, written)
            })
            .map_err(|e| Error::System(e.to_string()))?
            .join()
            .map_err(|_| Error::System("the host loop panicked".into()))
    })?;
    Ok(Deployment { report: rep?, log_records: written.map_err(|e| Error::io("log", e))? })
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
        format!("deadline misses: {}", rep.deadline_misses),
        format!("max |x| {:.3} m, max |theta| {:.3} rad", rep.max_abs_x_m, rep.max_abs_theta_rad),
    ]
}
