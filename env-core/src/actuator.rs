//! From command to motor force: amplifier (saturation, dead zone, lag, delay)
//! and motor (torque constant, back-EMF, bearing damping, rotor inertia).

use crate::effects::kinds::*;
use crate::profile::{Actuation, Profile};

/// The amplifier between the controller's command and the motor.
///
/// Absent effects take neutral values: an infinite limit, a zero dead zone, a
/// zero time constant (no lag), a zero delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Amplifier {
    /// Output limit in command units (A or V); infinite without `saturation`.
    pub limit: f64,
    /// Half-width of the dead zone in command units; 0 without `dead_zone`.
    pub dead_zone: f64,
    /// First-order lag time constant, s; 0 without `amp_lag`.
    pub time_constant_s: f64,
    /// Whole control periods between a command and its application.
    pub command_delay_samples: usize,
}

impl Amplifier {
    pub fn from_profile(p: &Profile) -> Self {
        let (sat, dz) = (p.params::<Saturation>(), p.params::<DeadZone>());
        let (limit, dead_zone) = match p.actuation {
            Actuation::Current => (sat.max_current_a, dz.dead_zone_current_a),
            Actuation::Voltage => (sat.max_voltage_v, dz.dead_zone_voltage_v),
            // An ideal force actuator has no amplifier limits.
            Actuation::Force => (f64::INFINITY, 0.0),
        };
        let delay = p.params::<Delay>();
        Amplifier {
            limit,
            dead_zone,
            time_constant_s: p.params::<AmpLag>().amp_time_constant_s,
            command_delay_samples: delay.command_delay_samples as usize,
        }
    }

    /// The static part of the amplifier: saturate, then remove the dead zone.
    ///
    /// Saturation comes first because it is the amplifier's own output limit;
    /// the dead zone is lost downstream (motor and belt), so the largest force
    /// comes from `limit - dead_zone`.
    #[inline]
    pub fn shape(&self, command: f64) -> f64 {
        let sat = command.clamp(-self.limit, self.limit);
        let mag = (sat.abs() - self.dead_zone).max(0.0);
        mag.copysign(sat)
    }

    /// The lagged output's mean over the next `h_s` seconds from `state`
    /// towards `target`: held over a substep, it gives the motor the exact
    /// impulse of the exponential, so the lag converges at second order in
    /// the substep (the end value held over the substep ran it half a
    /// substep early: first order).
    #[inline]
    pub fn lag_mean(&self, state: f64, target: f64, h_s: f64) -> f64 {
        self.lag_over(h_s).mean(state, target)
    }

    /// Advances the lagged output `state` towards `target` over `h_s` seconds
    /// (exact for a first-order lag under a held target).
    #[inline]
    pub fn lag(&self, state: f64, target: f64, h_s: f64) -> f64 {
        self.lag_over(h_s).end(state, target)
    }

    /// The lag's two factors over `h_s` seconds. They depend on `h_s` and
    /// the time constant only, so a period takes them once for its
    /// substeps: per substep, `expm1` and `exp` were 17 % of a diagnosis's
    /// time with amplifier lag on.
    #[inline]
    pub fn lag_over(&self, h_s: f64) -> Lag {
        if self.time_constant_s <= 0.0 {
            return Lag::NONE;
        }
        let x = h_s / self.time_constant_s;
        Lag { on: true, mean_factor: -(-x).exp_m1() / x, end_factor: (-h_s / self.time_constant_s).exp() }
    }
}

/// A first-order lag over one interval ([`Amplifier::lag_over`]): the
/// output's mean over it and its value at the end, from the output at the
/// start towards a held target. Without lag both are the target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lag {
    /// Whether the amplifier lags at all (`amp_lag` on).
    pub on: bool,
    /// `(1 - exp(-h/tau)) / (h/tau)`: the mean's share of the start's distance to the target.
    pub mean_factor: f64,
    /// `exp(-h/tau)`: the end's share of it.
    pub end_factor: f64,
}

impl Lag {
    /// No lag: the output is the target.
    pub const NONE: Lag = Lag { on: false, mean_factor: 0.0, end_factor: 0.0 };

    /// The output's mean over the interval.
    #[inline]
    pub fn mean(&self, state: f64, target: f64) -> f64 {
        if self.on {
            target + (state - target) * self.mean_factor
        } else {
            target
        }
    }

    /// The output at the interval's end.
    #[inline]
    pub fn end(&self, state: f64, target: f64) -> f64 {
        if self.on {
            target + (state - target) * self.end_factor
        } else {
            target
        }
    }
}

/// The motor and belt: amplifier output (A or V) to force on the cart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Force per unit of amplifier output: k_T k_g / r_m (N/A), alpha (N/V), or 1.
    pub gain_n_per_unit: f64,
    /// Velocity-proportional force of the motor: back-EMF (voltage mode) plus
    /// bearing damping seen at the cart, N s/m.
    pub damping_n_s_per_m: f64,
    /// Rotor and pulley inertia seen at the cart, gamma = J k_g^2 / r_m^2, kg.
    /// (The report's eq. A6 writes k_g; the rotor turns k_g x_dot / r_m, so
    /// its kinetic energy J (k_g x_dot / r_m)^2 / 2 gives k_g^2. Equal at the
    /// rig's k_g = 1.)
    pub rotor_mass_kg: f64,
}

impl Drive {
    /// Every motor-side term reflects to the cart through the shaft speed
    /// `k_g x_dot / r_m`: a torque at the shaft is a force `k_g / r_m` at the
    /// cart, so inertia, bearing damping and back-EMF all carry `k_g^2 / r_m^2`.
    pub fn from_profile(p: &Profile) -> Self {
        let k_t = p.rig_constants().torque_constant_n_m_per_a;
        let k_g = p.rig_constants().gear_ratio;
        let r_m = p.rig_constants().pulley_radius_m;
        let r_ohm = p.rig_constants().armature_resistance_ohm;
        if p.actuation == Actuation::Force {
            return Drive { gain_n_per_unit: 1.0, damping_n_s_per_m: 0.0, rotor_mass_kg: 0.0 };
        }
        let bearing = p.params::<Viscous>().bearing_damping_n_m_s_per_rad * k_g * k_g / (r_m * r_m);
        let rotor_mass_kg = p.params::<MotorInertia>().rotor_inertia_kg_m2 * k_g * k_g / (r_m * r_m);
        match p.actuation {
            Actuation::Current => Drive { gain_n_per_unit: k_t * k_g / r_m, damping_n_s_per_m: bearing, rotor_mass_kg },
            Actuation::Voltage => {
                // eq. A6: F = k_T k_g/(r_m R) V - (k_T k_g^2 k_e/(r_m^2 R) + B k_g^2/r_m^2) x_dot - gamma x_ddot
                // (the report has B k_g / r_m^2; see `rotor_mass_kg`)
                let emf = k_t * k_g * k_g * p.params::<BackEmf>().back_emf_v_s_per_rad / (r_m * r_m * r_ohm);
                Drive { gain_n_per_unit: k_t * k_g / (r_m * r_ohm), damping_n_s_per_m: emf + bearing, rotor_mass_kg }
            }
            Actuation::Force => unreachable!(),
        }
    }

    /// Motor force on the cart for amplifier output `u` at cart speed `x_dot`,
    /// excluding the rotor inertia (which the rigid body carries as mass).
    #[inline]
    pub fn force_n(&self, u: f64, x_dot_m_s: f64) -> f64 {
        self.gain_n_per_unit * u - self.damping_n_s_per_m * x_dot_m_s
    }
}

/// Longest delay in samples plus one (the `delay` effect allows up to 8).
pub const DELAY_CAPACITY: usize = 9;

/// A fixed-capacity delay line: what was pushed `d` pushes ago comes out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayLine<T: Copy> {
    buf: [T; DELAY_CAPACITY],
    head: usize,
}

impl<T: Copy> DelayLine<T> {
    /// A line whose past is `fill` everywhere.
    pub fn filled(fill: T) -> Self {
        DelayLine { buf: [fill; DELAY_CAPACITY], head: 0 }
    }

    /// Pushes `v` and returns the value pushed `delay` calls ago (`v` itself for 0).
    #[inline]
    pub fn push(&mut self, v: T, delay: usize) -> T {
        let cap = DELAY_CAPACITY;
        self.head = (self.head + 1) % cap;
        self.buf[self.head] = v;
        self.buf[(self.head + cap - delay.min(cap - 1)) % cap]
    }
}
