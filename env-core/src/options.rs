//! The env's keywords, typed and checked in one place.
//!
//! [`EnvOptions`] holds every keyword an env takes (`gymnasium.make(
//! "cartpend/Balance-v0", **kwargs)`, the vector envs, `RigEnv`) as the
//! caller gave it; [`TaskSpec::from_options`] checks each one against the
//! task and the profile, and builds the profile the env simulates and its
//! contract. Every error names the keyword and what it allows
//! (`command_range: must be in (0, 12] A (the amplifier range), got 13`), so
//! the Python layer forwards the keywords and checks only their names and
//! types. [`OPTIONS`] is the list of keywords with their meaning, the one
//! the envs' "unknown keyword" errors print.
//!
//! Why values and not parsed enums in [`EnvOptions`]: the keywords arrive as
//! a user typed them, and the message for a wrong one (`observation: must be
//! "measured", "state", ...`) belongs with the check, here, not in each front
//! end that parses them.

use crate::effects::EffectId;
use crate::error::{shown, ConfigError};
use crate::observation::{ObsKind, MAX_HISTORY_LENGTH};
use crate::profile::{Actuation, Profile};
use crate::scenario::{InitialState, Kick, Scenario};
use crate::task::{ActionSpec, ActionUnits, ObservationSpec, Reference, TaskDefaults, TaskKind, TaskSpec, Termination};

/// The history length an env keeps when `history_length` is not given.
pub const DEFAULT_HISTORY_LENGTH: i64 = 4;

/// The initial-state keyword: a named start or a box.
#[derive(Debug, Clone, PartialEq)]
pub enum StartOption {
    /// `"report"`: theta = 0.2 rad at rest (report eq. 49); other names are refused.
    Named(String),
    /// `(low, high)`, each `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`, drawn uniformly.
    Box { low: Vec<f64>, high: Vec<f64> },
}

/// One scale group of the `randomize` keyword: a factor in `[low, high]`
/// drawn at each reset multiplies every parameter in `paths`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleOption {
    pub name: String,
    pub low: f64,
    pub high: f64,
    pub paths: Vec<String>,
}

/// Every keyword of an env, as given; `None` (or empty): the task's or the
/// profile's default. See [`OPTIONS`] for what each means.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EnvOptions {
    /// The rig profile; default `report-rig`.
    pub profile: Option<Profile>,
    /// `"current"` or `"voltage"`; default the profile's.
    pub actuation: Option<String>,
    /// Effect switches by catalog name, applied in order.
    pub effects: Vec<(String, bool)>,
    /// Values by dotted path, applied in order.
    pub params: Vec<(String, f64)>,
    /// Domain randomization: `(path, low, high)`, drawn at every reset.
    pub randomize: Vec<(String, f64, f64)>,
    /// Domain randomization: scale groups (`randomize["scale"]`).
    pub randomize_scales: Vec<ScaleOption>,
    /// The profile the observer's model comes from; default the env's profile.
    pub observer_profile: Option<Profile>,
    /// `"measured"`, `"state"`, `"history"` or `"estimate"`; default `"measured"`.
    pub observation: Option<String>,
    /// Readings and commands a history keeps; default [`DEFAULT_HISTORY_LENGTH`].
    pub history_length: Option<i64>,
    /// `"normalized"` or `"physical"`; default `"normalized"`.
    pub action_units: Option<String>,
    /// The command a full action gives, A or V; default the amplifier range.
    pub command_range: Option<f64>,
    /// Episode length, s; default the task's.
    pub episode_length_s: Option<f64>,
    /// Episode length in control periods (wins over `episode_length_s`).
    pub max_episode_steps: Option<i64>,
    /// Taps on the pendulum; default the task's.
    pub kicks: Option<Vec<Kick>>,
    /// The initial-state distribution; default the task's.
    pub initial_state: Option<StartOption>,
    /// Termination angle, rad (tasks with an angle limit); default the task's.
    pub max_angle_rad: Option<f64>,
    /// Track's reference amplitude, m; default 0.2.
    pub reference_amplitude_m: Option<f64>,
    /// Track's reference period, s; default 8.
    pub reference_period_s: Option<f64>,
}

/// Which tasks take a keyword.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Takes {
    Every,
    /// Tasks with an angle limit (not SwingUp).
    WithAngleLimit,
    /// Tasks with a reference (Track).
    WithReference,
}

/// One keyword: its name, which tasks take it, and its meaning.
#[derive(Debug, Clone, Copy)]
pub struct OptionDoc {
    pub name: &'static str,
    pub takes: Takes,
    pub doc: &'static str,
}

const fn opt(name: &'static str, takes: Takes, doc: &'static str) -> OptionDoc {
    OptionDoc { name, takes, doc }
}

/// The env keywords, in the order the cards list them.
pub const OPTIONS: &[OptionDoc] = &[
    opt("actuation", Takes::Every, "\"current\" (A) or \"voltage\" (V); default: the profile's"),
    opt("profile", Takes::Every, "built-in name, path to a TOML file (see Profile.load), dict shaped like one (or {'base': NAME, ...overrides}), or cartpend.Profile"),
    opt("effects", Takes::Every, "dict of catalog effect name -> bool, e.g. {'coulomb': False}"),
    opt("params", Takes::Every, "dict of dotted parameter path -> value, e.g. {'rig.cart_mass_kg': 1.4}"),
    opt("randomize", Takes::Every, "dict of dotted parameter path -> (low, high), drawn at every reset; key 'scale': {name: {'factor': (low, high), 'paths': [...]}}, one factor on several parameters"),
    opt("observer_profile", Takes::Every, "profile the observer's model comes from (as 'profile'; the one a deployed policy's observer is built on), default: the env's profile"),
    opt("observation", Takes::Every, "\"measured\" (sensors, default), \"state\" (true state), \"history\" (last readings and commands) or \"estimate\" (Kalman filter)"),
    opt("history_length", Takes::Every, "readings and commands kept by observation=\"history\": an int in [1, 1000] (default 4)"),
    opt("action_units", Takes::Every, "\"normalized\" ([-1, 1], default) or \"physical\" (A or V)"),
    opt("command_range", Takes::Every, "the command (A or V) a full action (+-1 normalized) gives: (0, the amplifier range], default the amplifier range"),
    opt("episode_length_s", Takes::Every, "episode length in seconds (truncation)"),
    opt("max_episode_steps", Takes::Every, "episode length in control periods (overrides episode_length_s)"),
    opt("kicks", Takes::Every, "sequence of (time_s, delta_theta_dot_rad_s) taps on the pendulum"),
    opt("initial_state", Takes::Every, "\"report\" (theta = 0.2 rad) or (low, high), each [x, x_dot, theta, theta_dot]"),
    opt("max_angle_rad", Takes::WithAngleLimit, "termination angle |theta|, rad"),
    opt("reference_amplitude_m", Takes::WithReference, "amplitude A of x_ref, m (default 0.2)"),
    opt("reference_period_s", Takes::WithReference, "period T of x_ref, s (default 8)"),
];

impl OptionDoc {
    /// Whether an env of `kind` takes this keyword.
    pub fn taken_by(&self, kind: TaskKind) -> bool {
        let d = kind.defaults();
        match self.takes {
            Takes::Every => true,
            Takes::WithAngleLimit => d.max_angle_rad.is_some(),
            Takes::WithReference => d.reference.is_some(),
        }
    }
}

impl EnvOptions {
    /// The keywords an env of `kind` takes, in card order.
    pub fn names(kind: TaskKind) -> Vec<&'static str> {
        OPTIONS.iter().filter(|o| o.taken_by(kind)).map(|o| o.name).collect()
    }
}

impl TaskSpec {
    /// The contract an env of `kind` has on `profile` when no keyword
    /// changes it: actions in [-1, 1] scaled to the amplifier's range
    /// (clipped while `saturation` is on), the measured observation with
    /// commands in a history divided by that range, the task's episode
    /// length, angle limit, starts and kicks, and the profile's soft limit
    /// and control period. [`TaskSpec::from_options`] with no keyword.
    ///
    /// Why here: Rust users (benches, the tests, tools built on env-core)
    /// get the env's default contract in one call instead of writing the
    /// spec out, where a copy drifts from the envs' defaults.
    pub fn default_on(kind: TaskKind, profile: &Profile) -> Result<TaskSpec, ConfigError> {
        let o = EnvOptions { profile: Some(profile.clone()), ..EnvOptions::default() };
        Ok(TaskSpec::from_options(kind, &o)?.1)
    }

    /// The profile an env of `kind` simulates and its contract, from the
    /// env's keywords: every value checked here, each error naming its
    /// keyword. With no keyword set this is [`TaskSpec::default_on`] on
    /// `report-rig`.
    pub fn from_options(kind: TaskKind, o: &EnvOptions) -> Result<(Profile, TaskSpec), ConfigError> {
        let d = kind.defaults();
        refuse_foreign(kind, o)?;
        let profile = env_profile(o)?;
        let (range, unit) = amplifier_range(&profile)?;
        let period_s = profile.get("rig.control_period_s")?;
        let observer_profile = o.observer_profile.clone().map(|mut p| {
            p.actuation = profile.actuation;
            p
        });
        let spec = TaskSpec {
            kind,
            action: action(o, range, unit, &profile)?,
            observation: ObservationSpec {
                kind: observation_kind(o)?,
                layout: d.layout,
                command_limit: range,
                reading_bounds: None,
                observer_profile,
            },
            termination: Termination {
                max_angle_rad: max_angle(o, &d)?,
                x_limit_m: profile.get("effects.soft_limit.soft_limit_m")?,
                max_steps: episode_steps(o, &d, period_s)?,
            },
            scenario: Scenario { initial: start(o, &d)?, kicks: o.kicks.clone().unwrap_or(d.kicks) },
            reference: d.reference.map(|r| Reference {
                amplitude_m: o.reference_amplitude_m.unwrap_or(r.amplitude_m),
                period_s: o.reference_period_s.unwrap_or(r.period_s),
            }),
            reward_command_limit: range,
            period_s,
        };
        spec.validate()?;
        Ok((profile, spec))
    }
}

/// A keyword the task does not take (Balance's `reference_period_s`,
/// SwingUp's `max_angle_rad`) is refused, not ignored.
fn refuse_foreign(kind: TaskKind, o: &EnvOptions) -> Result<(), ConfigError> {
    let given = [
        ("max_angle_rad", o.max_angle_rad.is_some()),
        ("reference_amplitude_m", o.reference_amplitude_m.is_some()),
        ("reference_period_s", o.reference_period_s.is_some()),
    ];
    for (name, set) in given {
        if set && !EnvOptions::names(kind).contains(&name) {
            let msg = format!("the {} task does not take it; allowed: {}", kind.as_str(), EnvOptions::names(kind).join(", "));
            return Err(ConfigError::new(name, msg));
        }
    }
    Ok(())
}

/// The profile with the drive, the switches, the values and the randomized
/// ranges of the keywords on it, checked across fields after the values
/// (so that their order does not matter) and before the ranges (which are
/// checked against the values they scale).
fn env_profile(o: &EnvOptions) -> Result<Profile, ConfigError> {
    let mut p = o.profile.clone().unwrap_or_else(Profile::report_rig);
    if let Some(a) = &o.actuation {
        p.actuation = match a.as_str() {
            "current" => Actuation::Current,
            "voltage" => Actuation::Voltage,
            _ => return Err(ConfigError::new("actuation", format!("must be one of \"current\", \"voltage\", got {a:?}"))),
        };
    }
    for (name, on) in &o.effects {
        let id = EffectId::from_name(name).ok_or_else(|| {
            ConfigError::new("effects", format!("unknown effect {name:?}; allowed: {}", crate::effects::effect_names().join(", ")))
        })?;
        p.set_on(id, *on);
    }
    for (path, v) in &o.params {
        p.set(path, *v)?;
    }
    p.validate()?;
    for (path, low, high) in &o.randomize {
        p.set_randomize(path, *low, *high)?;
    }
    for g in &o.randomize_scales {
        p.set_randomize_scale(&g.name, g.low, g.high, &g.paths)?;
    }
    Ok(p)
}

/// The amplifier's range (A or V) and its unit: the envs drive the amplifier.
pub(crate) fn amplifier_range(p: &Profile) -> Result<(f64, &'static str), ConfigError> {
    let path = match p.actuation {
        Actuation::Current => "effects.saturation.max_current_a",
        Actuation::Voltage => "effects.saturation.max_voltage_v",
        Actuation::Force => {
            return Err(ConfigError::new(
                "actuation",
                "the envs drive the amplifier, so it must be \"current\" or \"voltage\"; the profile says \"force\"",
            ))
        }
    };
    Ok((p.get(path)?, p.actuation.unit()))
}

/// The action box: `command_range` (default the amplifier range) in the
/// keyword's units, clipped while the profile's amplifier saturates.
///
/// Why a narrower range: learners whose exploration noise is a fraction of
/// the box (SAC on the voltage drive: +-36 V against the LQR's 4 V rms).
/// The amplifier, the reward and the observer keep the amplifier range.
fn action(o: &EnvOptions, range: f64, unit: &str, p: &Profile) -> Result<ActionSpec, ConfigError> {
    let command_range = match o.command_range {
        None => range,
        Some(r) if !r.is_finite() => return Err(ConfigError::new("command_range", format!("must be finite, got {r}"))),
        Some(r) if !(r > 0.0 && r <= range) => {
            return Err(ConfigError::new("command_range", format!("must be in (0, {range}] {unit} (the amplifier range), got {r}")))
        }
        Some(r) => r,
    };
    let units = match o.action_units.as_deref() {
        None | Some("normalized") => ActionUnits::Normalized,
        Some("physical") => ActionUnits::Physical,
        Some(other) => {
            return Err(ConfigError::new("action_units", format!("must be \"normalized\" or \"physical\", got {other:?}")))
        }
    };
    ActionSpec::new(units, command_range, p.is_on(EffectId::Saturation))
}

/// The observation option, with the history length checked whichever option is chosen.
fn observation_kind(o: &EnvOptions) -> Result<ObsKind, ConfigError> {
    let k = o.history_length.unwrap_or(DEFAULT_HISTORY_LENGTH);
    if !(1..=MAX_HISTORY_LENGTH as i64).contains(&k) {
        return Err(ConfigError::new("history_length", format!("must be an int in [1, {MAX_HISTORY_LENGTH}], got {k}")));
    }
    ObsKind::parse(o.observation.as_deref().unwrap_or("measured"), k as usize)
}

/// The angle limit (`inf`: none, SwingUp).
fn max_angle(o: &EnvOptions, d: &TaskDefaults) -> Result<f64, ConfigError> {
    let Some(default) = d.max_angle_rad else { return Ok(f64::INFINITY) };
    let a = o.max_angle_rad.unwrap_or(default);
    if !(a > 0.0 && a <= std::f64::consts::PI) {
        return Err(ConfigError::new("max_angle_rad", format!("must be in (0, pi] rad, got {a}")));
    }
    Ok(a)
}

/// The longest episode, s: the rig's longest run, a week (issue 34: 1e300 s
/// overflowed the step count).
pub const MAX_EPISODE_LENGTH_S: f64 = 7.0 * 24.0 * 3600.0;
/// The longest episode in control periods.
pub const MAX_EPISODE_STEPS: i64 = 1_000_000_000;

/// Control periods an episode lasts: `max_episode_steps`, else
/// `episode_length_s` (default the task's) over the control period, rounded
/// half to even (as the Python envs did, so that no length changed), at least one.
fn episode_steps(o: &EnvOptions, d: &TaskDefaults, period_s: f64) -> Result<u64, ConfigError> {
    if let Some(m) = o.max_episode_steps {
        if !(1..=MAX_EPISODE_STEPS).contains(&m) {
            return Err(ConfigError::new("max_episode_steps", format!("must be in [1, {MAX_EPISODE_STEPS}], got {m}")));
        }
        return Ok(m as u64);
    }
    let length = o.episode_length_s.unwrap_or(d.episode_length_s);
    if !length.is_finite() {
        return Err(ConfigError::new("episode_length_s", format!("must be finite, got {length}")));
    }
    if !(length > 0.0 && length <= MAX_EPISODE_LENGTH_S) {
        return Err(ConfigError::new(
            "episode_length_s",
            format!("must be in (0, {MAX_EPISODE_LENGTH_S}] s (a week, the rig's longest run), got {}", shown(length)),
        ));
    }
    Ok((length / period_s).round_ties_even().max(1.0) as u64)
}

/// The initial-state box: the task's, the report's start, or the keyword's.
fn start(o: &EnvOptions, d: &TaskDefaults) -> Result<InitialState, ConfigError> {
    match &o.initial_state {
        None => Ok(d.initial),
        Some(StartOption::Named(n)) if n == "report" => Ok(InitialState::report()),
        Some(StartOption::Named(n)) => {
            Err(ConfigError::new("initial_state", format!("must be \"report\" or (low, high), got {n:?}")))
        }
        Some(StartOption::Box { low, high }) => {
            let four = |v: &Vec<f64>| <[f64; 4]>::try_from(v.as_slice()).ok();
            match (four(low), four(high)) {
                (Some(low), Some(high)) => Ok(InitialState { low, high }),
                _ => Err(ConfigError::new(
                    "initial_state",
                    format!("low and high must each have 4 entries [x, x_dot, theta, theta_dot], got {} and {}", low.len(), high.len()),
                )),
            }
        }
    }
}
