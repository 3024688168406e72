//! `cartpend-rig virtual-rig`: the simulator behind the rig protocol, in
//! real time, with fault injection; `--truth FILE` writes its true states.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use clap::Args;
use env_core::{InitialState, Scenario};

use crate::error::{Error, Result};
use crate::link::transport::{SerialTransport, Transport, UdpTransport};
use crate::log::output::{check_output, put, write_new_file};
use crate::log::truth::{truth_csv, TruthRow};
use crate::model::rig_model;
use crate::model::load_profile;
use crate::r#virtual::config::{FaultPlan, VirtualRigConfig};
use crate::r#virtual::rig_episode::EpisodeRecord;
use crate::r#virtual::serve::serve_virtual_rig;
use crate::link::guard::choose_security;
use crate::timing::say_stdout;
use super::keys::KeyArgs;

#[derive(Args)]
pub(crate) struct VirtualRigArgs {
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
    /// Write the simulator's true state at every tick here when the rig
    /// exits (CSV: episode, tick, time, state, latched command): what no
    /// host log holds; `log export LOG --mcap OUT --truth FILE` puts it
    /// beside the readings.
    #[arg(long, value_name = "FILE")]
    truth: Option<PathBuf>,
    /// Signed with --key (or the default key file, made there if missing), or --unsigned.
    #[command(flatten)]
    keys: KeyArgs,
}

/// The virtual rig the options describe, checked before anything is
/// announced, and the line saying how its link is secured.
fn virtual_rig_config(a: &VirtualRigArgs) -> Result<(VirtualRigConfig, String)> {
    let mut profile = load_profile(&a.profile)?;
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
    // The key last: a bad option never makes a key file.
    let (security, line) = choose_security(a.keys.key.as_deref(), a.keys.unsigned, true)?;
    cfg.security = security;
    Ok((cfg, line))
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

pub(crate) fn virtual_rig_cmd(a: VirtualRigArgs) -> Result<()> {
    // Refuse a bad option, profile or output before anything is announced.
    let (cfg, security) = virtual_rig_config(&a)?;
    if let Some(path) = &a.truth {
        check_output("--truth", path, &[])?;
    }
    let transport = virtual_rig_transport(&a)?;
    // After "virtual rig on ...", the line a caller waits for.
    say_stdout(&security);
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed)).map_err(|e| Error::System(e.to_string()))?;
    let episodes = serve_virtual_rig(&cfg, transport, stop)?;
    for (i, e) in episodes.iter().enumerate() {
        say_stdout(&format!(
            "episode {i}: {} ticks, {} commands, {} bad frames, watchdog held the output for {} ticks",
            e.ticks, e.commands_received, e.bad_frames_received, e.watchdog_ticks
        ));
    }
    if let Some(path) = &a.truth {
        let rows = truth_rows(&episodes, rig_model(&cfg.profile)?.period_s);
        write_new_file("--truth", path, &[], |w| put(w, truth_csv(&rows).as_bytes(), "--truth", path))?;
        say_stdout(&format!("true states of {} episode(s), {} ticks -> {}", episodes.len(), rows.len(), path.display()));
    }
    Ok(())
}

/// The episodes' true states as the truth file's rows: tick `k` of an
/// episode is at `k` periods of its own time.
fn truth_rows(episodes: &[EpisodeRecord], period_s: f64) -> Vec<TruthRow> {
    let mut rows = Vec::new();
    for (e, rec) in episodes.iter().enumerate() {
        for (k, state) in rec.true_state.iter().enumerate() {
            rows.push(TruthRow {
                episode: e as u32,
                tick: k as u64,
                rig_time_s: k as f64 * period_s,
                state: *state,
                latched_command: rec.latched_command.get(k).copied().unwrap_or(0.0),
                latched_seq: rec.latched_seq.get(k).copied().unwrap_or(0),
            });
        }
    }
    rows
}
