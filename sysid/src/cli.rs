//! The `cartpend-sysid` command line: find where the rig model and measurements disagree,
//! name the missing effect, add it, show the gap shrink. `main_with_args` is the whole tool.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, Parser, Subcommand, ValueEnum};
use env_core::{EffectId, Profile};
use crate::{check_plausible, check_rate_matches, read_csv_limited, write_csv, Repair, MAX_ROWS, MIN_ROWS};
use crate::ReplayMode;
use crate::{write_static, write_time_series};
use crate::{identify, Calibration, Options};
use crate::{BlockedCart, SteadySpeed};
use crate::{design, settle, synthesize_feedforward, Checked, DesignStep};
use crate::{default_amplitude, synthesize, truth_profile, Excitation, Hidden, SynthSpec};
use crate::{diagnose, DEFAULT_HORIZON_SAMPLES};

#[derive(Parser)]
#[command(name = "cartpend-sysid", version, about = "Sim-vs-real: find where the model and the measurements disagree, name the missing effect, fit it")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Replay {
    /// Free run for open-loop logs, shooting for balancing logs (median |theta| < pi/2).
    Auto,
    /// One simulation from the first measured state.
    Free,
    /// k-step-ahead predictions, each segment's start fitted (multiple shooting).
    Shooting,
}

#[derive(Subcommand)]
enum Command {
    /// Diagnose a measured log against a profile; write DIR/summary.json, profile.toml, report.md, plots.
    Fit(FitArgs),
    /// Make measured-like data from the simulator with effects the profile lacks (noise and quantization on).
    Synth(SynthArgs),
    /// Design the experiment that identifies each effect, or separates a look-alike pair (coulomb,dead_zone: pulses and coast-downs): a pure feedforward run, pulses sized from the model's breakaway, checked on rigs drawn from both members of the pair before it is written, with its safety envelope; with --out, its log on the model (the command column is what to send) and design.json.
    Design {
        /// Effects, comma-separated catalog names, e.g. coulomb,dead_zone.
        #[arg(long = "for", value_delimiter = ',', required = true)]
        effects: Vec<String>,
        /// Nominal profile TOML path or built-in name (its drive sets the command units).
        #[arg(long, default_value = "report-rig")]
        model: String,
        /// Length of each simulated run, s.
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Directory for one simulated log per experiment (design-1-coulomb+dead_zone.csv, ...): the command column is what to send the rig.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the report's Table 2 (current vs blocked force) and Table 5 (voltage vs steady speed) through the same loop.
    ReportTables {
        /// Output directory: DIR/table2, DIR/table5.
        #[arg(long)]
        out: PathBuf,
    },
}

/// Diagnose a measured log against a profile; write DIR/summary.json, profile.toml, report.md, plots.
#[derive(Args)]
struct FitArgs {
    /// Measured CSV: t, u, x, theta (optional x_dot, theta_dot), fixed rate.
    #[arg(long)]
    data: PathBuf,
    /// Profile TOML path, or a built-in name (report-rig, report-identified).
    #[arg(long, default_value = "report-rig")]
    model: String,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value = "auto")]
    replay: Replay,
    /// Samples per shooting segment.
    #[arg(long, default_value_t = DEFAULT_HORIZON_SAMPLES)]
    horizon: usize,
    /// Smallest held-out RMS reduction to name an effect (default: 0.10 free run, 0.03 shooting).
    #[arg(long)]
    min_gain: Option<f64>,
    /// Name at most this many effects.
    #[arg(long, default_value_t = 6)]
    max_effects: usize,
    /// Repairs to allow, comma-separated: drop-duplicates, interpolate-nan,
    /// fill-gaps (lost samples of a lossy link: the command held, the rows
    /// not compared), all.
    #[arg(long, default_value = "")]
    repair: String,
    /// Print the diagnosis time on stdout.
    #[arg(long)]
    time: bool,
    /// No progress on stderr.
    #[arg(long)]
    quiet: bool,
    /// Read at most this many rows (more is refused with a hint to cut the
    /// log): a diagnosis' time and memory grow with the rows.
    #[arg(long, default_value_t = MAX_ROWS)]
    max_rows: usize,
    /// Fit a log the plausibility checks rule out (commands far beyond the
    /// amplifier, x beyond the rail, a cart answering the command the wrong
    /// way round): the findings become warnings.
    #[arg(long)]
    allow_implausible: bool,
}

/// Make measured-like data from the simulator with effects the profile lacks (noise and quantization on).
#[derive(Args)]
struct SynthArgs {
    /// Nominal profile TOML path or built-in name.
    #[arg(long, default_value = "report-rig")]
    model: String,
    /// Hidden effect, EFFECT or EFFECT=key=value,key=value; repeat for several.
    #[arg(long)]
    hide: Vec<String>,
    #[arg(long, value_enum, default_value = "mix")]
    excitation: Excitation,
    /// Length of the log, s.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Open-loop command amplitude (A or V); default 4 A / 6 V.
    #[arg(long)]
    amplitude: Option<f64>,
    /// Initial pendulum angle, rad (default: pi, hanging, open loop; 0.05 balancing).
    #[arg(long)]
    theta0: Option<f64>,
    /// With --excitation balance: balance about a cart set-point moving
    /// as AMPLITUDE_M sin(2 pi t / PERIOD_S), ramped in over the first
    /// period (as `cartpend deploy --track-sine`), e.g. 0.15,1.5: the
    /// pendulum swings fast enough for pivot damping to show.
    #[arg(long, value_name = "AMPLITUDE_M,PERIOD_S")]
    track_sine: Option<String>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output CSV.
    #[arg(long)]
    out: PathBuf,
    /// Also write the truth profile (nominal + hidden effects) here.
    #[arg(long)]
    truth_out: Option<PathBuf>,
}

/// A profile by name or by path: env-core's one rule (`Profile::load`).
fn load_profile(spec: &str) -> Result<Profile, String> {
    Profile::load(spec).map_err(|e| e.to_string())
}

/// A number option must be finite and inside its range: a NaN passes every
/// `<` check and would silently turn a test or a length off.
fn check_option(name: &str, v: f64, low: f64, high: f64, low_open: bool) -> Result<(), String> {
    let above = if low_open { v > low } else { v >= low };
    if v.is_finite() && above && v <= high {
        Ok(())
    } else {
        let l = if low_open { "(" } else { "[" };
        Err(format!("--{name} {v}: allowed {l}{low}, {high}]"))
    }
}

/// `--track-sine AMPLITUDE_M,PERIOD_S`, each part checked against its range.
fn parse_track_sine(spec: &str) -> Result<env_core::Reference, String> {
    use env_core::task::{TRACK_SINE_MAX_AMPLITUDE_M, TRACK_SINE_MIN_PERIOD_S};
    let expected = || format!("--track-sine {spec}: expected AMPLITUDE_M,PERIOD_S (e.g. 0.15,1.5)");
    let (a, p) = spec.split_once(',').ok_or_else(expected)?;
    let (amplitude_m, period_s) = (a.trim().parse::<f64>().map_err(|_| expected())?, p.trim().parse::<f64>().map_err(|_| expected())?);
    check_option("track-sine amplitude", amplitude_m, 0.0, TRACK_SINE_MAX_AMPLITUDE_M, true)?;
    check_option("track-sine period", period_s, TRACK_SINE_MIN_PERIOD_S, 3600.0, false)?;
    Ok(env_core::Reference { amplitude_m, period_s })
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Fit(args) => run_fit(args),
        Command::Synth(args) => run_synth(args),
        Command::Design { effects, model, seconds, seed, out } => run_design(&effects, &model, seconds, seed, out.as_deref()),
        Command::ReportTables { out } => run_report_tables(&out),
    }
}

/// `fit`: diagnose a log, write the outputs.
fn run_fit(args: FitArgs) -> Result<(), String> {
    let FitArgs { data, model, out, replay, horizon, min_gain, max_effects, repair, time, quiet, max_rows, allow_implausible } = args;
    if let Some(g) = min_gain {
        check_option("min-gain", g, 0.0, 1.0, false)?;
    }
    if horizon < 2 {
        return Err(format!("--horizon {horizon}: allowed 2 or more samples"));
    }
    if max_rows < MIN_ROWS {
        return Err(format!("--max-rows {max_rows}: allowed {MIN_ROWS} or more"));
    }
    let nominal = load_profile(&model)?;
    let repair = Repair::parse(&repair).map_err(|e| e.to_string())?;
    let mut log = read_csv_limited(&data, repair, max_rows).map_err(|e| format!("{}: {e}", data.display()))?;
    check_rate_matches(&log, nominal.rig_constants().control_period_s).map_err(|e| format!("{}: {e}", data.display()))?;
    let p = check_plausible(&log, &nominal);
    if !p.errors.is_empty() && !allow_implausible {
        let list = p.errors.iter().map(|e| format!("\n  - {e}")).collect::<String>();
        return Err(format!("{}: not a log of this rig (profile {model}):{list}\n(--allow-implausible fits it anyway)", data.display()));
    }
    log.warnings.extend(p.errors.into_iter().chain(p.warnings));
    if !quiet {
        eprintln!("read {} rows ({:.1} s of log); diagnosing", log.len(), log.duration_s());
    }
    for r in &log.repairs {
        eprintln!("repaired: {r}");
    }
    for w in &log.warnings {
        eprintln!("warning: {w}");
    }
    let started = Instant::now();
    let mode = match replay {
        Replay::Auto => None,
        Replay::Free => Some(ReplayMode::Free),
        Replay::Shooting => Some(ReplayMode::Shooting { horizon }),
    };
    let opts = Options { min_gain, max_effects, progress: !quiet, ..Options::default() };
    let mode = mode.or_else(|| Some(ReplayMode::auto(&log, horizon)));
    let d = diagnose(log, &nominal, mode, &opts);
    let secs = started.elapsed().as_secs_f64();
    let s = write_time_series(&out, &d, &data.display().to_string(), &model, secs).map_err(|e| e.to_string())?;
    let names: Vec<&str> = s.named_effects.iter().map(|e| e.name.as_str()).collect();
    eprintln!("named: {}; gap {:.4} -> {:.4}; wrote {}", if names.is_empty() { "nothing".into() } else { names.join(", ") }, s.gap_total_before, s.gap_total_after, out.display());
    if time {
        println!("diagnosis of {} samples ({:.1} s of log): {secs:.2} s", d.experiment.log.len(), d.experiment.log.duration_s());
    }
    Ok(())
}

/// `synth`: a measured-like log from the simulator.
fn run_synth(args: SynthArgs) -> Result<(), String> {
    let SynthArgs { model, hide, excitation, seconds, amplitude, theta0, track_sine, seed, out, truth_out } = args;
    check_option("seconds", seconds, 0.0, 3600.0, true)?;
    if let Some(a) = amplitude {
        check_option("amplitude", a, 0.0, 1000.0, false)?;
    }
    if let Some(t) = theta0 {
        check_option("theta0", t, -std::f64::consts::PI, std::f64::consts::PI, false)?;
    }
    let nominal = load_profile(&model)?;
    let rows = (seconds / nominal.rig_constants().control_period_s).round() as usize;
    if rows < MIN_ROWS {
        return Err(format!("--seconds {seconds}: gives {rows} rows at the profile's rate; a log needs at least {MIN_ROWS}"));
    }
    let hidden = hide.iter().map(|h| Hidden::parse(h)).collect::<Result<Vec<_>, _>>().map_err(|e| e.to_string())?;
    let truth = truth_profile(&nominal, &hidden).map_err(|e| e.to_string())?;
    let mut spec = if excitation == Excitation::Balance {
        SynthSpec::balance(seconds)
    } else {
        SynthSpec::open_loop(excitation, seconds, nominal.actuation)
    };
    spec.amplitude = amplitude.unwrap_or(default_amplitude(nominal.actuation));
    if let Some(t) = theta0 {
        spec.theta0_rad = t;
    }
    spec.seed = seed;
    if let Some(t) = &track_sine {
        if excitation != Excitation::Balance {
            return Err("--track-sine: only with --excitation balance (the set-point is the balancing controller's)".into());
        }
        spec.track_sine = Some(parse_track_sine(t)?);
    }
    let log = synthesize(&truth, &spec).map_err(|e| e.to_string())?;
    write_csv(&out, &log).map_err(|e| e.to_string())?;
    if let Some(p) = truth_out {
        std::fs::write(&p, truth.to_toml_string()).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    let xmax = log.x_m.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    eprintln!("wrote {} ({} samples, |x| <= {xmax:.3} m)", out.display(), log.len());
    Ok(())
}

/// `report-tables`: the report's Table 2 and Table 5 through the loop.
fn run_report_tables(out: &Path) -> Result<(), String> {
    let t2 = BlockedCart::table2();
    let nom2 = BlockedCart::nominal();
    let opts2 = Options {
        calibrate: vec![Calibration { path: "rig.torque_constant_n_m_per_a".into(), low: 0.03, high: 0.09 }],
        ..Options::default()
    };
    let started = Instant::now();
    let o2 = identify(&t2, &nom2, 12.0, &opts2);
    let input2: Vec<f64> = t2.rows.iter().map(|r| r.0).collect();
    write_static(&out.join("table2"), "Table 2: current (A) vs force with the cart blocked (N)", &t2, &nom2, &o2, &input2, started.elapsed().as_secs_f64())
        .map_err(|e| e.to_string())?;
    let dz = o2.profile.values::<env_core::effects::kinds::DeadZone>().dead_zone_current_a;
    let slope = o2.profile.rig_constants().pulley_radius_m / o2.profile.rig_constants().torque_constant_n_m_per_a;
    println!("Table 2: I = {slope:.4} F + {dz:.4}   (report: I = 0.482 F + 2.51)");
    let t5 = SteadySpeed::table5();
    let nom5 = SteadySpeed::nominal();
    let started = Instant::now();
    let o5 = identify(&t5, &nom5, 10.0, &Options::default());
    let input5: Vec<f64> = t5.rows.iter().map(|r| r.1).collect();
    write_static(&out.join("table5"), "Table 5: steady speed (m/s) vs voltage (V)", &t5, &nom5, &o5, &input5, started.elapsed().as_secs_f64())
        .map_err(|e| e.to_string())?;
    let fc = o5.profile.values::<env_core::effects::kinds::Coulomb>().coulomb_n;
    let eps = o5.profile.values::<env_core::effects::kinds::Viscous>().rail_viscous_n_s_per_m;
    println!(
        "Table 5: mu_c = {:.4} (F_c = {fc:.3} N), eps = {eps:.4} N s/m   (report LS: 0.7318, 4.4595; 2-row solve: 0.7230, 5.1343)",
        fc / SteadySpeed::normal_force_n(&o5.profile)
    );
    Ok(())
}

/// `design`: the experiments for the named effects, printed, each run
/// checked on the model's rigs (`design_check::settle`); with `out`, each
/// run's log on the model (the command column is what to send the rig) and
/// `design.json` (the schedules' envelopes and checks). A run that fails
/// its check is an error, and nothing is written.
fn run_design(names: &[String], model: &str, seconds: f64, seed: u64, out: Option<&Path>) -> Result<(), String> {
    check_option("seconds", seconds, 0.0, 3600.0, true)?;
    let ids = names
        .iter()
        .map(|n| EffectId::from_name(n.trim()).ok_or_else(|| format!("--for {n:?}: unknown effect; allowed: {}", env_core::effect_names().join(", "))))
        .collect::<Result<Vec<_>, _>>()?;
    let nominal = load_profile(model)?;
    let rows = (seconds / nominal.rig_constants().control_period_s).round() as usize;
    if rows < MIN_ROWS {
        return Err(format!("--seconds {seconds}: gives {rows} rows at the profile's rate; a log needs at least {MIN_ROWS}"));
    }
    let truth = truth_profile(&nominal, &[]).map_err(|e| e.to_string())?;
    let steps = design(&ids, &nominal, seconds);
    let mut checked = Vec::new();
    for (i, step) in steps.iter().enumerate() {
        eprintln!("checking {}. {} on the model's rigs ...", i + 1, step.effects.join(" + "));
        checked.push(settle(step, &nominal, seed)?);
    }
    let mut files = Vec::new();
    for (i, (step, check)) in steps.iter().zip(&checked).enumerate() {
        println!("{}. {}: {}", i + 1, step.effects.join(" + "), step.experiment);
        let Some(c) = check else {
            println!("   not one open-loop run: run it on the rig as described");
            continue;
        };
        print_check(c);
        let log = synthesize_feedforward(&truth, &c.plan.commands, c.plan.theta0_rad, seed).map_err(|e| e.to_string())?;
        files.push((format!("design-{}-{}.csv", i + 1, step.effects.join("+")), log));
    }
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        for (name, log) in &files {
            write_csv(&dir.join(name), log).map_err(|e| e.to_string())?;
            println!("wrote {} ({} samples)", dir.join(name).display(), log.len());
        }
        let record = design_record(&steps, &checked, model, seed);
        let path = dir.join("design.json");
        std::fs::write(&path, serde_json::to_string_pretty(&record).map_err(|e| e.to_string())? + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// A checked run's envelope and member checks, for the user.
fn print_check(c: &Checked) {
    let e = &c.envelope;
    println!("   {:?} run, pure feedforward: {} samples, largest command {:.2} of the amplifier's {:.1}, pulses held {} s",
             c.plan.excitation, c.plan.commands.len(), e.max_abs_command, e.amplifier_limit, c.plan.gentleness.pulse_s);
    println!("   safety: in simulation the cart stays within {:.3} m (soft limit {:.2} m) and the pendulum within {:.2} rad of hanging;",
             e.simulated_max_abs_x_m, e.soft_limit_m, e.simulated_max_swing_rad);
    println!("   stop the run by hand if the cart passes {:.2} m or the pendulum swings past {:.2} rad", e.stop_beyond_m, e.stop_swing_rad);
    for m in &c.members {
        println!("   checked: a rig with {} = {:.4} is named [{}], fitted {}", m.param, m.value, m.named.join(", "),
                 m.fitted.map_or("-".into(), |f| format!("{f:.4}")));
    }
}

/// design.json: what was designed, on which model, and how each run checked.
fn design_record(steps: &[DesignStep], checked: &[Option<Checked>], model: &str, seed: u64) -> serde_json::Value {
    let runs: Vec<serde_json::Value> = steps.iter().zip(checked).enumerate().map(|(i, (s, c))| {
        serde_json::json!({
            "step": i + 1,
            "effects": s.effects,
            "experiment": s.experiment,
            "file": c.as_ref().map(|_| format!("design-{}-{}.csv", i + 1, s.effects.join("+"))),
            "excitation": c.as_ref().map(|c| format!("{:?}", c.plan.excitation)),
            "feedforward": c.is_some(),
            "pulse_s": c.as_ref().map(|c| c.plan.gentleness.pulse_s),
            "theta0_rad": c.as_ref().map(|c| c.plan.theta0_rad),
            "envelope": c.as_ref().map(|c| &c.envelope),
            "checks": c.as_ref().map(|c| &c.members),
        })
    }).collect();
    serde_json::json!({ "model": model, "seed": seed, "runs": runs })
}

/// `cartpend-sysid ARGS...`: `args` as a process gets them (the program name first). Returns
/// the exit status: 0, or 1 with the error on stderr. As clap does, `--help` and a bad argument
/// print and end the process. The `cartpend-sysid` binary and the wheel's `cartpend-sysid`
/// (through the Python extension: `cartpend._core.run_tool`) both run this.
pub fn main_with_args<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    match run(Cli::parse_from(args)) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
