//! Episode set-up: initial-state distributions and pendulum kicks.

use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::dynamics::State;
use crate::error::{shown, ConfigError};

/// A uniform box the initial state is drawn from, `[x, x_dot, theta, theta_dot]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InitialState {
    pub low: [f64; 4],
    pub high: [f64; 4],
}

impl InitialState {
    /// Exactly this state, every episode.
    pub fn fixed(s: [f64; 4]) -> Self {
        InitialState { low: s, high: s }
    }

    /// The report's initial condition, eq. 49: theta = 0.2 rad, all else 0.
    pub fn report() -> Self {
        InitialState::fixed([0.0, 0.0, 0.2, 0.0])
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        const NAMES: [&str; 4] = ["x_m", "x_dot_m_s", "theta_rad", "theta_dot_rad_s"];
        for i in 0..4 {
            let (lo, hi) = (self.low[i], self.high[i]);
            if !lo.is_finite() || !hi.is_finite() || lo > hi {
                return Err(ConfigError::new(
                    format!("initial_state.{}", NAMES[i]),
                    format!("must be a finite range with low <= high, got [{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }

    /// Checks the box against where a start may lie: x inside the soft
    /// limit `x_limit_m` (a start beyond it ends at once), the velocities
    /// within the observation bounds (a start the sensors cannot show is no
    /// start the rig can have), theta within a turn either way (SwingUp's
    /// starts straddle pi). Issue 34: x = 100 m and x_dot = 50 m/s were
    /// accepted.
    pub fn check_bounds(&self, x_limit_m: f64) -> Result<(), ConfigError> {
        const NAMES: [&str; 4] = ["x_m", "x_dot_m_s", "theta_rad", "theta_dot_rad_s"];
        // (bound, as the error prints it)
        const BOUNDS: [(f64, &str); 3] = [(10.0, "10"), (2.0 * std::f64::consts::PI, "6.28319"), (50.0, "50")];
        for i in 0..4 {
            for (side, v) in [("low", self.low[i]), ("high", self.high[i])] {
                let (inside, range) = if i == 0 {
                    (v.abs() < x_limit_m, format!("(-{x_limit_m}, {x_limit_m}) m (inside the soft limit)"))
                } else {
                    let (b, text) = BOUNDS[i - 1];
                    (v.abs() <= b, format!("[-{text}, {text}]"))
                };
                if !inside {
                    return Err(ConfigError::new(format!("initial_state {side}[{i}] ({})", NAMES[i]), format!("must be in {range}, got {}", shown(v))));
                }
            }
        }
        Ok(())
    }

    /// Draws a state; a fixed component draws nothing from the stream.
    pub fn sample(&self, rng: &mut Xoshiro256PlusPlus) -> State {
        let mut a = [0.0; 4];
        for i in 0..4 {
            a[i] = if self.high[i] > self.low[i] { rng.random_range(self.low[i]..self.high[i]) } else { self.low[i] };
        }
        State::from_array(a)
    }
}

/// An impulsive tap on the pendulum: its angular velocity jumps at `time_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kick {
    pub time_s: f64,
    pub delta_theta_dot_rad_s: f64,
}

/// The largest kick, rad/s either way: the observation's theta_dot bound. A
/// tap beyond it is no tap (issue 34: `kick(1e308)` was accepted, and the
/// divergence it caused blamed the profile).
pub const MAX_KICK_RAD_S: f64 = 50.0;

/// Everything about an episode that is not the rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub initial: InitialState,
    pub kicks: Vec<Kick>,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario { initial: InitialState::report(), kicks: Vec::new() }
    }
}

impl Scenario {
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.initial.validate()?;
        for (i, k) in self.kicks.iter().enumerate() {
            if !k.time_s.is_finite() || k.time_s < 0.0 {
                return Err(ConfigError::new(format!("kicks[{i}].time_s"), format!("must be >= 0 s, got {}", k.time_s)));
            }
            let d = k.delta_theta_dot_rad_s;
            if !(d.is_finite() && d.abs() <= MAX_KICK_RAD_S) {
                return Err(ConfigError::new(
                    format!("kicks[{i}].delta_theta_dot_rad_s"),
                    format!("must be a finite number in [-{MAX_KICK_RAD_S}, {MAX_KICK_RAD_S}] rad/s, got {}", shown(d)),
                ));
            }
        }
        Ok(())
    }
}
