//! `cartpend-rig`: the virtual rig, deploying a policy on a rig, and log export.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::{Args, Parser, Subcommand};
use env_core::{InitialState, Scenario};

use rig::{say_stdout, Error, FaultPlan, Policy, Result, SerialTransport, Transport, UdpTransport, VirtualRigConfig};

#[derive(Parser)]
#[command(name = "cartpend-rig", about = "Deploy policies on the cart-pendulum rig (or the virtual rig) at 200 Hz")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Serve the simulator behind the rig protocol, in real time, with fault injection.
    VirtualRig(VirtualRigArgs),
    /// Run a policy on a rig for N seconds, print live status, write the log.
    Deploy(DeployArgs),
    /// Work with run logs.
    Log {
        #[command(subcommand)]
        cmd: LogCmd,
    },
}

#[derive(Args)]
struct VirtualRigArgs {
    /// Listen on this UDP address (loopback, e.g. 127.0.0.1:9000).
    #[arg(long, conflicts_with = "pty")]
    udp: Option<SocketAddr>,
    /// Serve on a new pseudo-terminal instead; its path is printed.
    #[arg(long)]
    pty: bool,
    /// Rig profile: a built-in name or a TOML path.
    #[arg(long, default_value = "report-rig")]
    profile: String,
    /// Switch an effect on (repeatable), e.g. --on pivot_damping.
    #[arg(long = "on", value_name = "EFFECT")]
    effects_on: Vec<String>,
    /// Set a profile parameter (repeatable), e.g.
    /// --set effects.pivot_damping.pivot_damping_n_m_s_per_rad=1.0
    #[arg(long = "set", value_name = "PATH=VALUE")]
    sets: Vec<String>,
    /// Initial state x,x_dot,theta,theta_dot (default: the report's, theta = 0.2 rad).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    initial: Option<Vec<f64>>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The encoder's count at the track centre: a real encoder counts from
    /// wherever it powered up, and the host's homing has to find this.
    #[arg(long, default_value_t = 0, value_name = "COUNTS", allow_negative_numbers = true)]
    encoder_offset: i64,
    /// Serve this many host sessions, then exit (default: until Ctrl-C).
    #[arg(long)]
    episodes: Option<u32>,
    /// Exit if no host came within this many seconds.
    #[arg(long)]
    idle_timeout: Option<f64>,
    /// Drop each sensor frame and each command with this probability.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Delay every sensor frame by this many seconds.
    #[arg(long, default_value_t = 0.0)]
    delay: f64,
    /// Add a uniform random delay in [0, JITTER] s.
    #[arg(long, default_value_t = 0.0)]
    jitter: f64,
    /// Add a spike of --spike-rad to the angle reading at this time (s).
    #[arg(long)]
    spike_at: Option<f64>,
    #[arg(long, default_value_t = 1.0)]
    spike_rad: f64,
    /// Cut the link at this time (s).
    #[arg(long)]
    disconnect_at: Option<f64>,
    /// Stop sending sensor frames at this time (s).
    #[arg(long)]
    silence_at: Option<f64>,
    /// Damage every frame from this time (s) on.
    #[arg(long)]
    malformed_at: Option<f64>,
    /// Put the pendulum upright at rest at this time (s): a person lifting it
    /// into range during `deploy --startup`.
    #[arg(long)]
    lift_at: Option<f64>,
    /// A helper at the rig: whenever the motor has been disabled for this
    /// long (s) with the pendulum down, put it upright at rest, as a person
    /// does between balancing episodes (`cartpend.RigEnv` resets); push a
    /// cart stranded beyond a soft-limit switch back inside after 1 s.
    /// With `deploy --startup`, keep it above the start-up's rest and
    /// re-zero time (four swing periods, about 6 s, plus settling).
    #[arg(long, value_name = "SECONDS")]
    assist: Option<f64>,
}

#[derive(Args)]
struct DeployArgs {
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
}

#[derive(Subcommand)]
enum LogCmd {
    /// Write a log as CSV (t,u,x,theta,x_dot,theta_dot,...), the sim-vs-real input.
    Export {
        log: PathBuf,
        #[arg(long)]
        csv: PathBuf,
    },
    /// Print what a log holds.
    Info { log: PathBuf },
}

/// The virtual rig the options describe, checked before anything is announced.
fn virtual_rig_config(a: &VirtualRigArgs) -> Result<VirtualRigConfig> {
    let mut profile = rig::load_profile(&a.profile)?;
    for name in &a.effects_on {
        let id = env_core::EffectId::from_name(name).ok_or_else(|| {
            Error::config(format!("--on {name}"), format!("unknown effect; known: {}", env_core::effect_names().join(", ")))
        })?;
        profile.set_on(id, true);
    }
    for kv in &a.sets {
        let (path, v) = kv.split_once('=').ok_or_else(|| Error::config(format!("--set {kv}"), "expected PATH=VALUE"))?;
        let v = v.parse::<f64>().map_err(|e| Error::config(format!("--set {kv}"), e.to_string()))?;
        profile.set(path, v)?;
    }
    let mut cfg = VirtualRigConfig::new(profile);
    cfg.seed = a.seed;
    cfg.encoder_offset_counts = a.encoder_offset;
    if let Some(s) = &a.initial {
        if s.len() != 4 {
            return Err(Error::config("--initial", format!("expected 4 values x,x_dot,theta,theta_dot, got {}", s.len())));
        }
        cfg.scenario = Scenario { initial: InitialState::fixed([s[0], s[1], s[2], s[3]]), kicks: vec![] };
    }
    cfg.max_episodes = a.episodes;
    cfg.idle_timeout_s = a.idle_timeout;
    cfg.faults = FaultPlan {
        loss_probability: a.loss,
        delay_s: a.delay,
        jitter_s: a.jitter,
        spike_at_s: a.spike_at,
        spike_rad: a.spike_rad,
        disconnect_at_s: a.disconnect_at,
        silence_at_s: a.silence_at,
        malformed_at_s: a.malformed_at,
        lift_at_s: a.lift_at,
        assist_after_s: a.assist,
        seed: a.seed,
    };
    if let Some(t) = a.assist {
        if !(t.is_finite() && t > 0.0) {
            return Err(Error::config("--assist", format!("must be a time > 0 s, got {t}")));
        }
    }
    cfg.validate()?;
    Ok(cfg)
}

/// The rig end the virtual rig serves on: a new pseudo-terminal or a UDP port.
fn virtual_rig_transport(a: &VirtualRigArgs) -> Result<Box<dyn Transport>> {
    if a.pty {
        let (rig_end, host_end, path) = SerialTransport::pty_pair().map_err(|e| Error::Link(e.to_string()))?;
        say_stdout(&format!("virtual rig on serial://{path}"));
        // The host end must stay open for the pty to stay up.
        std::mem::forget(host_end);
        Ok(Box::new(rig_end))
    } else {
        let addr = a.udp.ok_or_else(|| Error::Unsupported("give --udp 127.0.0.1:PORT or --pty".into()))?;
        let t = UdpTransport::bind(addr).map_err(|e| Error::Link(format!("cannot listen on {addr}: {e}")))?;
        say_stdout(&format!("virtual rig on udp://{}", t.local_addr()));
        Ok(Box::new(t))
    }
}

fn virtual_rig_cmd(a: VirtualRigArgs) -> Result<()> {
    // Refuse a bad option or profile before anything is announced.
    let cfg = virtual_rig_config(&a)?;
    let transport = virtual_rig_transport(&a)?;
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)).map_err(|e| Error::System(e.to_string()))?;
    let episodes = rig::serve_virtual_rig(&cfg, transport, stop)?;
    for (i, e) in episodes.iter().enumerate() {
        say_stdout(&format!(
            "episode {i}: {} ticks, {} commands, {} bad frames, watchdog held the output for {} ticks",
            e.ticks, e.commands_received, e.bad_frames_received, e.watchdog_ticks
        ));
    }
    Ok(())
}

/// `policy` tracking the sine of `--track-sine AMPLITUDE_M,PERIOD_S`.
fn tracking(policy: Box<dyn Policy>, spec: &str) -> Result<Box<dyn Policy>> {
    let field = "--track-sine";
    let parse = |s: &str| s.trim().parse::<f64>().map_err(|e| Error::config(field, format!("expected AMPLITUDE_M,PERIOD_S (e.g. 0.15,1.5): `{s}`: {e}")));
    let (amplitude, period) = spec.split_once(',').ok_or_else(|| Error::config(field, format!("expected AMPLITUDE_M,PERIOD_S (e.g. 0.15,1.5), got `{spec}`")))?;
    Ok(Box::new(rig::Tracking::new(policy, field, parse(amplitude)?, parse(period)?)?))
}

fn deploy_cmd(a: DeployArgs) -> Result<bool> {
    if a.track_sine.is_some() && a.policy.ends_with(".json") {
        return Err(Error::config("--track-sine", "is for lqr and the Table 7 cases; an exported policy tracks its own reference"));
    }
    let mut policy: Box<dyn Policy> = if a.policy.ends_with(".json") {
        Box::new(rig::MlpPolicy::for_rig(std::path::Path::new(&a.policy), &a.profile)?)
    } else {
        rig::policy_by_name(&a.policy)?
    };
    if let Some(spec) = &a.track_sine {
        policy = tracking(policy, spec)?;
    }
    if let Some(r) = a.angle_range {
        policy = Box::new(rig::WithRange::checked(policy, "--angle-range", r)?);
    }
    let opts = rig::DeployOptions {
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
    };
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)).map_err(|e| Error::System(e.to_string()))?;
    let d = rig::deploy(&opts, policy, stop, &say_stdout)?;
    for line in rig::summary(&d) {
        say_stdout(&line);
    }
    Ok(!d.report.reason().is_safety_stop())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Die (safely: SIGTERM is a Ctrl-C) with the parent that started us.
    if let Err(e) = rig::die_with_parent() {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    let r = match cli.cmd {
        Cmd::VirtualRig(a) => virtual_rig_cmd(a).map(|_| true),
        Cmd::Deploy(a) => deploy_cmd(a),
        Cmd::Log { cmd: LogCmd::Export { log, csv } } => rig::read_log(&log).and_then(|l| {
            let text = rig::log_to_csv(&l)?;
            std::fs::write(&csv, text).map_err(|e| Error::io(format!("cannot write {}", csv.display()), e))?;
            say_stdout(&format!("{} records ({} torn bytes, {} corrupt) -> {}", l.records.len(), l.torn_bytes, l.corrupt, csv.display()));
            Ok(true)
        }),
        Cmd::Log { cmd: LogCmd::Info { log } } => rig::read_log(&log).map(|l| {
            for (k, v) in &l.meta {
                say_stdout(&format!("{k} = {v}"));
            }
            say_stdout(&format!("records: {}, corrupt: {}, torn bytes at the end: {}", l.records.len(), l.corrupt, l.torn_bytes));
            if let Some(r) = l.records.last() {
                let stop = if r.has(rig::flags::STOP) { "stop" } else { "no stop" };
                say_stdout(&format!("last record: cycle {}, t {:.3} s, {stop}, command {}", r.cycle, r.t_s, r.command));
            }
            true
        }),
    };
    match r {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(2),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
