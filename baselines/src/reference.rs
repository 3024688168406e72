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

    /// dx/dt of the reference, m/s: 0 between the jumps of a step or square
    /// wave (a controller feeds it forward; a jump is no rate).
    pub fn rate_m_s(&self, t_s: f64) -> f64 {
        match *self {
            Reference::Sine { amplitude_m, period_s } => {
                let w = 2.0 * std::f64::consts::PI / period_s;
                amplitude_m * w * (w * t_s).cos()
            }
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_is_the_derivative() {
        let r = Reference::Sine { amplitude_m: 0.2, period_s: 8.0 };
        let h = 1e-6;
        for t in [0.0, 1.3, 4.9] {
            let fd = (r.x_m(t + h) - r.x_m(t - h)) / (2.0 * h);
            assert!((fd - r.rate_m_s(t)).abs() < 1e-8);
        }
        assert_eq!(Reference::Constant { x_m: 0.3 }.rate_m_s(2.0), 0.0);
    }
}
