//! Reference trajectories for the cart position (report 2.3: track x).

use serde::{Deserialize, Serialize};

/// A cart-position reference as a function of time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reference {
    /// Hold one position, m.
    Constant { x_m: f64 },
    /// 0 until `at_s`, then `to_m`.
    Step { at_s: f64, to_m: f64 },
    /// +-amplitude, switching every half period.
    Square { amplitude_m: f64, period_s: f64 },
    /// amplitude sin(2 pi t / period).
    Sine { amplitude_m: f64, period_s: f64 },
}

impl Reference {
    pub fn x_m(&self, t_s: f64) -> f64 {
        match *self {
            Reference::Constant { x_m } => x_m,
            Reference::Step { at_s, to_m } => if t_s >= at_s { to_m } else { 0.0 },
            Reference::Square { amplitude_m, period_s } => {
                if (t_s / period_s).fract() < 0.5 { amplitude_m } else { -amplitude_m }
            }
            Reference::Sine { amplitude_m, period_s } => amplitude_m * (2.0 * std::f64::consts::PI * t_s / period_s).sin(),
        }
    }
}
