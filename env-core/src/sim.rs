//! One rig over one control period: zero-order hold, substeps, sensors.
//!
//! The batch and the single environment both step through [`step_env`], so
//! there is one copy of the physics.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::actuator::{DelayLine, Lag};
use crate::dynamics::{set_sin_cos_memory, sin_cos_memory, State};
use crate::error::ConfigError;
use crate::model::Model;
use crate::profile::Profile;
use crate::randomize::sample_model;
use crate::scenario::Scenario;
use crate::sensors::{Observation, SensorMemory};

/// Nothing remembered: the next `sin_cos_memo` calls the library.
pub(crate) const FORGOTTEN: (f64, f64, f64) = (f64::NAN, 0.0, 0.0);

/// Everything about one environment except its rigid-body state.
#[derive(Debug, Clone)]
pub struct EnvSlot {
    /// This episode's model (a draw of the randomized parameters).
    pub model: Model,
    /// This environment's own random stream (noise, randomization, start).
    pub rng: Xoshiro256PlusPlus,
    /// Control periods since the reset.
    pub steps: u64,
    /// Lagged amplifier output, command units.
    pub amp_state: f64,
    /// The amplifier output that reached the motor at the end of the last
    /// period (0 while the soft limit cuts it), command units.
    pub applied: f64,
    pub command_line: DelayLine<f64>,
    pub measurement_line: DelayLine<Observation>,
    pub sensor_memory: SensorMemory,
    /// The `(angle, sin, cos)` this env's last period ended on
    /// ([`crate::dynamics::sin_cos_memo`]), where its next period starts
    /// ([`step_env`]): the angle is the state's, so the period's first
    /// substep rotates from it instead of calling the library. Kept per
    /// env, not per thread, so an env's values never depend on which env
    /// its thread stepped before; `NAN` angle after a reset.
    pub trig_memory: (f64, f64, f64),
}

impl EnvSlot {
    pub fn new(model: Model, seed: u64) -> Self {
        EnvSlot {
            model,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            steps: 0,
            amp_state: 0.0,
            applied: 0.0,
            command_line: DelayLine::filled(0.0),
            measurement_line: DelayLine::filled([0.0; 4]),
            sensor_memory: SensorMemory::default(),
            trig_memory: FORGOTTEN,
        }
    }

    /// Time since the reset, s.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.model.period_s
    }
}

/// Starts a new episode: re-seeds (if asked), draws the model and the initial
/// state, and takes the first reading.
pub fn reset_env(
    slot: &mut EnvSlot,
    state: &mut State,
    profile: &Profile,
    scenario: &Scenario,
    seed: Option<u64>,
) -> Result<Observation, ConfigError> {
    if let Some(seed) = seed {
        slot.rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    }
    let model = sample_model(profile, &mut slot.rng)?;
    Ok(start_episode(slot, state, model, scenario))
}

/// [`reset_env`] with the model already compiled: a batch without
/// randomization passes its nominal model, so a reset does no string
/// look-ups or validation. The random stream is the same (an empty
/// `[randomize]` table draws nothing).
pub fn reset_env_with_model(slot: &mut EnvSlot, state: &mut State, model: Model, scenario: &Scenario, seed: Option<u64>) -> Observation {
    if let Some(seed) = seed {
        slot.rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    }
    start_episode(slot, state, model, scenario)
}

/// The episode's model in place, the initial state drawn, the first reading.
fn start_episode(slot: &mut EnvSlot, state: &mut State, model: Model, scenario: &Scenario) -> Observation {
    slot.model = model;
    *state = scenario.initial.sample(&mut slot.rng);
    slot.steps = 0;
    slot.amp_state = 0.0;
    slot.applied = 0.0;
    slot.command_line = DelayLine::filled(0.0);
    slot.trig_memory = FORGOTTEN;
    let obs = slot.model.sensors.prime(&mut slot.sensor_memory, state, &mut slot.rng);
    slot.measurement_line = DelayLine::filled(obs);
    obs
}

/// One substep of `h` seconds with the amplifier's output (its mean over the
/// substep, `lag` being the amplifier's lag over `h`) on the motor while `enabled`.
/// Where the cart crosses the soft-limit switch inside the substep, the
/// substep is split at the crossing (located on x, as the rail end is), so
/// the cut converges at second order in the substep.
///
/// This and the period's two halves are `inline(always)`: with a second
/// caller (`crate::lanes`) the compiler stopped inlining them and the
/// substep into [`step_env`], and one env's step took 8 % more
/// instructions under callgrind (3,800 -> 4,110 a step).
#[inline(always)]
pub(crate) fn drive_substep(m: &Model, s: State, amp: f64, target: f64, (h, lag): (f64, &Lag), enabled: bool) -> State {
    let on = |dt: f64| if enabled { m.amp.lag_mean(amp, target, dt) } else { 0.0 };
    let next = m.substep(s, if enabled { lag.mean(amp, target) } else { 0.0 }, h);
    if m.motor_enabled(next.x_m) == enabled || !m.soft_limit_m.is_finite() {
        return next;
    }
    let (a, b) = (s.x_m.abs() - m.soft_limit_m, next.x_m.abs() - m.soft_limit_m);
    if a == b {
        return next;
    }
    let tau = (h * a / (a - b)).clamp(0.0, h);
    let at_switch = m.substep(s, on(tau), tau);
    let amp_there = m.amp.lag(amp, target, tau);
    let rest = h - tau;
    let after = if enabled { 0.0 } else { m.amp.lag_mean(amp_there, target, rest) };
    m.substep(at_switch, after, rest)
}

/// Advances one control period under `command` (A, V or N) and returns the
/// observation taken at its end.
#[inline]
pub fn step_env(slot: &mut EnvSlot, state: &mut State, command: f64, scenario: &Scenario) -> Observation {
    set_sin_cos_memory(slot.trig_memory);
    let target = begin_period(slot, state, command, scenario);
    let m = &slot.model;
    let h = m.substep_s();
    let mut s = *state;
    let mut amp = slot.amp_state;
    let lag = m.amp.lag_over(h);
    for _ in 0..m.substeps {
        s = drive_substep(m, s, amp, target, (h, &lag), m.motor_enabled(s.x_m));
        amp = lag.end(amp, target);
    }
    slot.trig_memory = sin_cos_memory();
    end_period(slot, state, s, amp)
}

/// The period's start, before any substep: the kicks due now, then the
/// command through its delay line and the amplifier's static shape.
/// Returns the amplifier's target for the period, command units.
#[inline(always)]
pub(crate) fn begin_period(slot: &mut EnvSlot, state: &mut State, command: f64, scenario: &Scenario) -> f64 {
    let m = &slot.model;
    for kick in &scenario.kicks {
        if (kick.time_s / m.period_s).round() as u64 == slot.steps {
            state.theta_dot_rad_s += kick.delta_theta_dot_rad_s;
        }
    }
    let held = slot.command_line.push(command, m.amp.command_delay_samples);
    m.amp.shape(held)
}

/// The period's end, after its substeps reached `s` with amplifier output
/// `amp`: the state stored, the output that reached the motor, the clock,
/// and the reading taken (through the measurement delay).
#[inline(always)]
pub(crate) fn end_period(slot: &mut EnvSlot, state: &mut State, s: State, amp: f64) -> Observation {
    let m = &slot.model;
    // What reaches the motor at the period's end: the switch's state there,
    // also when the cart crossed it inside the last substep.
    let out = if m.motor_enabled(s.x_m) { amp } else { 0.0 };
    *state = s;
    slot.amp_state = amp;
    slot.applied = out;
    slot.steps += 1;
    let fresh = m.sensors.measure(&mut slot.sensor_memory, state, &mut slot.rng);
    slot.measurement_line.push(fresh, m.sensors.measurement_delay_samples)
}
