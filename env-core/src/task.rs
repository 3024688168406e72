//! The task spec: the environment's contract beside its physics.
//!
//! One [`TaskSpec`] says everything a learner and the rig agree on: the
//! action box and its scaling to a command, the observation option and the
//! task's own entries (Track's reference), the reward with its weights,
//! termination and truncation, the initial-state box and the kicks.
//! envpool's `EnvSpec` is the model: the simulated batch ([`crate::TaskBatch`]),
//! the Python envs, `RigEnv` and the rig host read this one definition, so
//! that a policy meets the same contract in simulation and on the rig.

use crate::error::{ConfigError, StepError};
use crate::model::Model;
use crate::observation::{Layout, ObsKind, Observer};
use crate::profile::Profile;
use crate::scenario::{InitialState, Kick, Scenario};

/// The three tasks of the benchmark.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// Keep the pendulum up and the cart near the centre, through kicks.
    Balance,
    /// Balance while the cart follows x_ref(t) = A sin(2 pi t / T).
    Track,
    /// From hanging down, swing up inside the soft limits and balance.
    SwingUp,
}

/// Weights of the reward's factors; see [`TaskSpec::reward`].
pub const CENTRE_WEIGHT: f64 = 0.5;
pub const EFFORT_WEIGHT: f64 = 0.1;
/// Track's position error at which the centre factor bottoms out, m. At
/// 0.25 m (before) PPO learned to balance but followed the 0.2 m sine to
/// only 0.10 m rms; at 0.05 m it follows it to under 0.03 m (docs/baselines.md).
pub const TRACK_ERROR_SCALE_M: f64 = 0.05;
/// Track's second, wide error scale, m, and its weight in the centre
/// factor's error. Why: with the 5 cm scale alone the factor is flat beyond
/// 5 cm, so a policy lagging the reference by more got no pull toward it:
/// one of five fast-recipe seeds balanced and never followed (0.20 m rms,
/// docs/baselines.md). The wide term pulls from as far as the reference's
/// own amplitude; added to the narrow one (not traded against it), it
/// leaves the pull near the reference as it was.
pub const TRACK_WIDE_ERROR_SCALE_M: f64 = 0.25;
pub const TRACK_WIDE_WEIGHT: f64 = 0.5;

/// SwingUp's pendulum speed at which the spin factor bottoms out, rad/s,
/// and that factor's weight. Without it PPO learns to spin the pendulum
/// round (half the upright reward on average, with no catch to learn);
/// DeepMind Control's cartpole swing-up has the same "small velocity"
/// factor, with the same margin and floor.
pub const SWINGUP_SPIN_SCALE_RAD_S: f64 = 5.0;
pub const SPIN_WEIGHT: f64 = 0.5;

/// A task's defaults: what an env gets when no keyword changes it.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskDefaults {
    pub episode_length_s: f64,
    pub initial: InitialState,
    pub kicks: Vec<Kick>,
    /// `None`: the task has no angle limit (SwingUp).
    pub max_angle_rad: Option<f64>,
    pub layout: Layout,
    /// Track's reference: amplitude m, period s.
    pub reference: Option<Reference>,
}

impl TaskKind {
    pub const ALL: [TaskKind; 3] = [TaskKind::Balance, TaskKind::Track, TaskKind::SwingUp];

    pub fn parse(name: &str) -> Result<TaskKind, ConfigError> {
        match name.to_ascii_lowercase().as_str() {
            "balance" => Ok(TaskKind::Balance),
            "track" => Ok(TaskKind::Track),
            "swingup" | "swing_up" => Ok(TaskKind::SwingUp),
            _ => Err(ConfigError::new("task", format!("must be \"balance\", \"track\" or \"swingup\", got {name:?}"))),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            TaskKind::Balance => "balance",
            TaskKind::Track => "track",
            TaskKind::SwingUp => "swingup",
        }
    }

    /// The defaults written on each env's card.
    pub fn defaults(self) -> TaskDefaults {
        let near_upright = InitialState { low: [-0.05, -0.05, -0.2, -0.2], high: [0.05, 0.05, 0.2, 0.2] };
        let pi = std::f64::consts::PI;
        match self {
            TaskKind::Balance => TaskDefaults {
                episode_length_s: 10.0,
                initial: near_upright,
                kicks: vec![
                    Kick { time_s: 3.0, delta_theta_dot_rad_s: 0.6 },
                    Kick { time_s: 6.0, delta_theta_dot_rad_s: -0.6 },
                ],
                max_angle_rad: Some(0.5),
                layout: Layout::Raw,
                reference: None,
            },
            TaskKind::Track => TaskDefaults {
                episode_length_s: 20.0,
                initial: near_upright,
                kicks: Vec::new(),
                max_angle_rad: Some(0.5),
                layout: Layout::Raw,
                reference: Some(Reference { amplitude_m: 0.2, period_s: 8.0 }),
            },
            TaskKind::SwingUp => TaskDefaults {
                episode_length_s: 10.0,
                initial: InitialState { low: [-0.05, -0.05, pi - 0.05, -0.05], high: [0.05, 0.05, pi + 0.05, 0.05] },
                kicks: Vec::new(),
                max_angle_rad: None,
                layout: Layout::Trig,
                reference: None,
            },
        }
    }
}

/// What an action is: a fraction of the command range or the command itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionUnits {
    /// In [-1, 1], times the command range.
    Normalized,
    /// In A or V, in [-range, range].
    Physical,
}

impl ActionUnits {
    pub fn as_str(self) -> &'static str {
        match self {
            ActionUnits::Normalized => "normalized",
            ActionUnits::Physical => "physical",
        }
    }
}

/// The action box and how an action becomes a command (A, V or N).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionSpec {
    pub units: ActionUnits,
    pub low: f64,
    pub high: f64,
    /// Command per action unit: the command range for normalized actions, 1 for physical ones.
    pub scale: f64,
    /// Clip actions to the box. Only while the profile's amplifier
    /// saturates: with `saturation` off a command beyond the box is applied
    /// as sent, so that removing saturation is an ablation.
    pub clip: bool,
}

impl ActionSpec {
    /// Actions in `units` over a command range of +-`range` (A or V).
    pub fn new(units: ActionUnits, range: f64, clip: bool) -> Result<ActionSpec, ConfigError> {
        if !(range.is_finite() && range > 0.0) {
            return Err(ConfigError::new("command_range", format!("must be finite and > 0, got {range}")));
        }
        let (low, high, scale) = match units {
            ActionUnits::Normalized => (-1.0, 1.0, range),
            ActionUnits::Physical => (-range, range, 1.0),
        };
        Ok(ActionSpec { units, low, high, scale, clip })
    }

    /// The command for action `a` of environment `index`.
    #[inline]
    pub fn command(&self, index: usize, a: f64) -> Result<f64, StepError> {
        if !a.is_finite() {
            return Err(StepError::NonFinite { index, value: a });
        }
        let a = if self.clip { a.clamp(self.low, self.high) } else { a };
        Ok(a * self.scale)
    }

    /// The largest command magnitude inside the box (normalizes commands in a history and the reward).
    pub fn command_limit(&self) -> f64 {
        self.scale * self.low.abs().max(self.high.abs())
    }

    /// What an action may be, for error messages.
    pub fn describe(&self, unit: &str) -> String {
        format!("allowed: finite numbers in [{}, {}] (x {} {unit})", self.low, self.high, self.scale)
    }
}

/// Largest amplitude of a sine the report's LQR balances about
/// (`deploy --track-sine`, `sysid synth --track-sine`), m: inside the
/// report rig's +-0.5 m soft limits with room for the cart's lag behind it.
pub const TRACK_SINE_MAX_AMPLITUDE_M: f64 = 0.3;
/// Shortest period of such a sine, s: a faster one topples the report's LQR.
pub const TRACK_SINE_MIN_PERIOD_S: f64 = 1.0;

/// Track's reference x_ref(t) = amplitude sin(2 pi t / period).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    pub amplitude_m: f64,
    pub period_s: f64,
}

impl Reference {
    /// Entries a reference adds after the observer's: x_ref(t), dx_ref/dt.
    /// The env and the rig's policy loop both write them through
    /// [`Reference::write_entries`], so the two cannot drift apart.
    pub const ENTRIES: usize = 2;

    /// Writes x_ref and dx_ref/dt at `t_s` into `out[..Reference::ENTRIES]`.
    #[inline]
    pub fn write_entries(&self, t_s: f64, out: &mut [f32]) {
        out[0] = self.at(t_s) as f32;
        out[1] = self.rate_m_s(t_s) as f32;
    }

    #[inline]
    pub fn at(&self, t_s: f64) -> f64 {
        self.amplitude_m * (2.0 * std::f64::consts::PI / self.period_s * t_s).sin()
    }

    /// dx_ref/dt at `t_s`, m/s.
    #[inline]
    pub fn rate_m_s(&self, t_s: f64) -> f64 {
        let w = 2.0 * std::f64::consts::PI / self.period_s;
        self.amplitude_m * w * (w * t_s).cos()
    }

    /// The set-point x_ref (m) and its rate (m/s) at `t_s` for a loop that
    /// starts balancing at rest (`deploy --track-sine`, `sysid synth
    /// --track-sine`): the sine times a ramp from 0 to 1 over the first
    /// period. Why: at full amplitude from t = 0 the set-point's speed jumps
    /// to 2 pi A / T (0.63 m/s for 0.15 m every 1.5 s), and on the virtual
    /// rig from its 0.2 rad start that ran the cart into the soft limit
    /// within 0.7 s.
    pub fn ramped_in(&self, t_s: f64) -> (f64, f64) {
        let (ramp, ramp_rate) = if t_s < self.period_s { (t_s.max(0.0) / self.period_s, 1.0 / self.period_s) } else { (1.0, 0.0) };
        let (x, v) = (self.at(t_s), self.rate_m_s(t_s));
        (ramp * x, ramp * v + ramp_rate * x)
    }

    /// The largest |dx_ref/dt|, m/s.
    pub fn max_rate_m_s(&self) -> f64 {
        self.amplitude_m * 2.0 * std::f64::consts::PI / self.period_s
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Cause {
    /// |theta| > the angle limit (terminated).
    Angle = 1,
    /// |x| >= the soft limit (terminated).
    SoftLimit = 2,
    /// The episode's length ran out (truncated).
    TimeLimit = 3,
}

impl Cause {
    pub fn as_str(self) -> &'static str {
        match self {
            Cause::Angle => "angle",
            Cause::SoftLimit => "soft_limit",
            Cause::TimeLimit => "time_limit",
        }
    }

    /// 0 for "still running", else the cause's code (for numpy buffers).
    pub fn code(c: Option<Cause>) -> u8 {
        c.map_or(0, |c| c as u8)
    }
}

/// Termination and truncation thresholds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Termination {
    /// |theta| above it terminates; `inf` for no angle limit.
    pub max_angle_rad: f64,
    /// |x| at or beyond it terminates (the profile's soft limit), m.
    pub x_limit_m: f64,
    /// Control periods after which the episode is truncated.
    pub max_steps: u64,
}

impl Termination {
    /// Why `(x, theta)` ends the episode, if it does: the angle first. On
    /// the rig `x` and `theta` are the measured values, in simulation the
    /// true state.
    #[inline]
    pub fn terminated_by(&self, x_m: f64, theta_rad: f64) -> Option<Cause> {
        if theta_rad.abs() > self.max_angle_rad {
            Some(Cause::Angle)
        } else if x_m.abs() >= self.x_limit_m {
            Some(Cause::SoftLimit)
        } else {
            None
        }
    }

    /// Terminated, truncated, and the cause (termination wins).
    #[inline]
    pub fn outcome(&self, x_m: f64, theta_rad: f64, steps: u64) -> (bool, bool, Option<Cause>) {
        let term = self.terminated_by(x_m, theta_rad);
        let truncated = steps >= self.max_steps;
        let cause = term.or(if truncated { Some(Cause::TimeLimit) } else { None });
        (term.is_some(), truncated, cause)
    }
}

/// What the policy sees: the observer option, and the task's entries after it.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservationSpec {
    pub kind: ObsKind,
    pub layout: Layout,
    /// Commands in a history are divided by it (A or V).
    pub command_limit: f64,
    /// Replaces the default +- bounds of one reading's entries.
    pub reading_bounds: Option<Vec<f64>>,
    /// The profile the observer's model is compiled from (the estimate's
    /// physics and noise figures): the one a deployed policy's observer is
    /// built on. `None`: the env's own profile.
    ///
    /// Why: an env that simulates a rig other than the policy's nominal one
    /// (a robustness variant, a transfer rig) would otherwise hand the
    /// policy an estimator that knows that rig, which no deployed observer
    /// does, and predict a transfer better than the rig gives.
    pub observer_profile: Option<Profile>,
}

impl ObservationSpec {
    /// The model the observer runs on: `observer_profile`'s, else `own`.
    pub fn observer_model(&self, own: &Model) -> Result<Model, ConfigError> {
        match &self.observer_profile {
            Some(p) => Model::from_profile(p),
            None => Ok(*own),
        }
    }

    /// A fresh observer of this option for an env whose own nominal model is
    /// `own`: the simulated batch's, and the rig's (fed its readings).
    pub fn observer(&self, own: &Model) -> Result<Observer, ConfigError> {
        let mut o = Observer::new(self.kind, self.layout, &self.observer_model(own)?, self.command_limit)?;
        if let Some(b) = &self.reading_bounds {
            o = o.with_reading_bounds(b)?;
        }
        Ok(o)
    }
}

/// The whole contract of one env (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct TaskSpec {
    pub kind: TaskKind,
    pub action: ActionSpec,
    pub observation: ObservationSpec,
    pub termination: Termination,
    pub scenario: Scenario,
    /// Track's reference (None for the other tasks).
    pub reference: Option<Reference>,
    /// The command that makes the effort factor bottom out (the amplifier range), A or V.
    pub reward_command_limit: f64,
    /// Control period, s (time = steps x period).
    pub period_s: f64,
}

impl TaskSpec {
    /// Checks the values that the constructors of the parts do not.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.scenario.validate()?;
        let t = &self.termination;
        let angle_ok = t.max_angle_rad == f64::INFINITY || (t.max_angle_rad > 0.0 && t.max_angle_rad <= std::f64::consts::PI);
        if !angle_ok {
            return Err(ConfigError::new("max_angle_rad", format!("must be in (0, pi] rad (or inf: none), got {}", t.max_angle_rad)));
        }
        if !(t.x_limit_m.is_finite() && t.x_limit_m > 0.0) {
            return Err(ConfigError::new("x_limit_m", format!("must be finite and > 0 m, got {}", t.x_limit_m)));
        }
        self.scenario.initial.check_bounds(t.x_limit_m)?;
        if t.max_steps == 0 {
            return Err(ConfigError::new("max_episode_steps", "must be >= 1, got 0"));
        }
        if !(self.reward_command_limit.is_finite() && self.reward_command_limit > 0.0) {
            return Err(ConfigError::new("command_limit", format!("must be finite and > 0, got {}", self.reward_command_limit)));
        }
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(ConfigError::new("rig.control_period_s", format!("must be finite and > 0 s, got {}", self.period_s)));
        }
        if let Some(r) = &self.reference {
            if !(r.amplitude_m.is_finite() && r.amplitude_m >= 0.0 && r.amplitude_m < t.x_limit_m) {
                return Err(ConfigError::new(
                    "reference_amplitude_m",
                    format!("must be in [0, {}) m (inside the soft limit), got {}", t.x_limit_m, r.amplitude_m),
                ));
            }
            if !(r.period_s.is_finite() && r.period_s > 0.0) {
                return Err(ConfigError::new("reference_period_s", format!("must be finite and > 0 s, got {}", r.period_s)));
            }
        }
        Ok(())
    }

    /// Time after `steps` control periods, s.
    #[inline]
    pub fn time_s(&self, steps: u64) -> f64 {
        steps as f64 * self.period_s
    }

    /// The cart's target position at time `t_s`: Track's reference, else the centre.
    #[inline]
    pub fn x_ref(&self, t_s: f64) -> f64 {
        self.reference.map_or(0.0, |r| r.at(t_s))
    }

    /// The reward of one step, in [0, 1]:
    ///
    /// r = (1 + cos theta) / 2 * (1 - 0.5 c) * (1 - 0.1 min((u / u_max)^2, 1)) * s,
    ///
    /// c = min((x / x_soft)^2, 1) for Balance and SwingUp, and for Track
    /// c = min((e / 0.05 m)^2, 1) + 0.5 min((e / 0.25 m)^2, 1), e = x - x_ref
    /// (so Track's centre factor runs from 1 down to 0.25);
    /// s = 1 - 0.5 min((theta_dot / 5 rad/s)^2, 1) for SwingUp, 1 for the others;
    /// u the command that reached the motor. Computed on the true state in
    /// simulation, on the measured reading on the rig.
    #[inline]
    pub fn reward(&self, x_m: f64, theta_rad: f64, theta_dot_rad_s: f64, applied: f64, t_s: f64) -> f64 {
        let e = match &self.reference {
            Some(r) => {
                let err = x_m - r.at(t_s);
                let narrow = (err * err * (1.0 / (TRACK_ERROR_SCALE_M * TRACK_ERROR_SCALE_M))).min(1.0);
                let wide = (err * err * (1.0 / (TRACK_WIDE_ERROR_SCALE_M * TRACK_WIDE_ERROR_SCALE_M))).min(1.0);
                narrow + TRACK_WIDE_WEIGHT * wide
            }
            None => (x_m * x_m * (1.0 / (self.termination.x_limit_m * self.termination.x_limit_m))).min(1.0),
        };
        let u = applied * (1.0 / self.reward_command_limit);
        let spin = if self.kind == TaskKind::SwingUp {
            let w = theta_dot_rad_s * (1.0 / SWINGUP_SPIN_SCALE_RAD_S);
            1.0 - SPIN_WEIGHT * (w * w).min(1.0)
        } else {
            1.0
        };
        0.5 * (1.0 + theta_rad.cos()) * (1.0 - CENTRE_WEIGHT * e) * (1.0 - EFFORT_WEIGHT * (u * u).min(1.0)) * spin
    }

    /// Entries the task writes after the observer's (Track: x_ref and its
    /// rate; x_ref alone does not tell a rising reference from a falling one,
    /// so without the rate the observation would not be Markov).
    pub fn extra_width(&self) -> usize {
        self.reference.map_or(0, |_| Reference::ENTRIES)
    }

    /// +- bounds of the task's own entries.
    pub fn extra_bounds(&self) -> Vec<f64> {
        self.reference.iter().flat_map(|r| [r.amplitude_m, r.max_rate_m_s()]).collect()
    }

    /// Writes the task's own entries at time `t_s` into `out[..extra_width()]`.
    #[inline]
    pub fn write_extra(&self, t_s: f64, out: &mut [f32]) {
        if let Some(r) = &self.reference {
            r.write_entries(t_s, out);
        }
    }
}
