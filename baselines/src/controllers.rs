//! Controllers that turn an observation into an amplifier command.

use env_core::Actuation;

/// A policy over the measured observation `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
pub trait Controller: Send + Sync {
    /// The amplifier command (A, V or N, as the controller was built for).
    fn command(&mut self, obs: &[f64; 4]) -> f64;
    /// Forgets any internal state (integrators) at an episode start.
    fn reset(&mut self) {}
    /// A short name for tables.
    fn name(&self) -> String;
}

/// How a force demand becomes an amplifier command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForceMap {
    /// Ideal current per newton, I = k_F F (report eq. 17: k_F = r_m/k_T).
    Ideal { amps_per_newton: f64 },
    /// Report Appendix Ie: no command for |F| <= threshold, else
    /// I = slope F +- offset (eq. 20 fitted to Table 2).
    DeadZoneCompensated { slope_a_per_n: f64, offset_a: f64, threshold_n: f64 },
    /// The gain is already in the command's unit (voltage designs, force input).
    Direct,
    /// Voltage drive, back-EMF aside (the caller adds k_e x_dot / r): the
    /// armature voltage that drives the current of F, V = (R r / k_T) F, plus
    /// the amplifier's dead zone in the force's direction.
    Voltage { volts_per_newton: f64, dead_zone_v: f64 },
}

impl ForceMap {
    /// The report's k_F, A/N (eq. 17: r_m / k_T).
    pub const REPORT_AMPS_PER_NEWTON: f64 = 0.4392;
    /// The report's k_F = 0.4392 A/N.
    pub const REPORT_IDEAL: ForceMap = ForceMap::Ideal { amps_per_newton: Self::REPORT_AMPS_PER_NEWTON };
    /// The report's Appendix Ie map.
    pub const REPORT_DEAD_ZONE: ForceMap =
        ForceMap::DeadZoneCompensated { slope_a_per_n: 0.482, offset_a: 2.51, threshold_n: 1.0 };

    pub fn apply(&self, force_n: f64) -> f64 {
        match *self {
            ForceMap::Ideal { amps_per_newton } => amps_per_newton * force_n,
            ForceMap::DeadZoneCompensated { slope_a_per_n, offset_a, threshold_n } => {
                if force_n > threshold_n {
                    slope_a_per_n * force_n + offset_a
                } else if force_n < -threshold_n {
                    slope_a_per_n * force_n - offset_a
                } else {
                    0.0
                }
            }
            ForceMap::Direct => force_n,
            ForceMap::Voltage { volts_per_newton, dead_zone_v } => {
                if force_n == 0.0 {
                    0.0
                } else {
                    volts_per_newton * force_n + dead_zone_v * force_n.signum()
                }
            }
        }
    }
}

/// State feedback u = -K obs, mapped to the amplifier's unit.
#[derive(Debug, Clone, PartialEq)]
pub struct StateFeedback {
    pub k: [f64; 4],
    pub map: ForceMap,
    pub label: String,
}

impl Controller for StateFeedback {
    fn command(&mut self, obs: &[f64; 4]) -> f64 {
        let u: f64 = -(0..4).map(|i| self.k[i] * obs[i]).sum::<f64>();
        self.map.apply(u)
    }

    fn name(&self) -> String {
        self.label.clone()
    }
}

/// The four gain sets of the report's Table 7.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReportCase {
    /// Current drive, no filter: Q = diag(1000, 1, 1000, 1).
    CurrentUnfiltered,
    /// Current drive, filtered derivative: Q = diag(400, 1, 700, 1).
    CurrentFiltered,
    /// Current drive, dead-zone compensated, filtered: Q = diag(55, 1, 580, 1). Best on the rig.
    CurrentDeadZone,
    /// Voltage drive, filtered: Q = diag(400, 1, 700, 1).
    VoltageFiltered,
}

impl ReportCase {
    pub const ALL: [ReportCase; 4] =
        [ReportCase::CurrentUnfiltered, ReportCase::CurrentFiltered, ReportCase::CurrentDeadZone, ReportCase::VoltageFiltered];

    /// Table 7 as printed.
    pub fn table7_gain(self) -> [f64; 4] {
        match self {
            ReportCase::CurrentUnfiltered => [-30.5919, -31.5916, -123.7538, -28.6351],
            ReportCase::CurrentFiltered => [-19.4070, -24.2971, -101.9407, -23.4733],
            ReportCase::CurrentDeadZone => [-7.2231, -15.9656, -77.7324, -17.5079],
            ReportCase::VoltageFiltered => [-19.3516, -22.2838, -79.3598, -18.0547],
        }
    }

    /// The state weights Q of Table 7 (R = 1 throughout).
    pub fn q_diag(self) -> [f64; 4] {
        match self {
            ReportCase::CurrentUnfiltered => [1000.0, 1.0, 1000.0, 1.0],
            ReportCase::CurrentFiltered | ReportCase::VoltageFiltered => [400.0, 1.0, 700.0, 1.0],
            ReportCase::CurrentDeadZone => [55.0, 1.0, 580.0, 1.0],
        }
    }

    pub fn actuation(self) -> Actuation {
        match self {
            ReportCase::VoltageFiltered => Actuation::Voltage,
            _ => Actuation::Current,
        }
    }

    pub fn force_map(self) -> ForceMap {
        match self {
            ReportCase::CurrentDeadZone => ForceMap::REPORT_DEAD_ZONE,
            ReportCase::VoltageFiltered => ForceMap::Direct,
            _ => ForceMap::REPORT_IDEAL,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ReportCase::CurrentUnfiltered => "lqr-current-unfiltered",
            ReportCase::CurrentFiltered => "lqr-current-filtered",
            ReportCase::CurrentDeadZone => "lqr-current-deadzone",
            ReportCase::VoltageFiltered => "lqr-voltage-filtered",
        }
    }

    /// The report's rig controller for this case, with Table 7's gains.
    pub fn controller(self) -> StateFeedback {
        StateFeedback { k: self.table7_gain(), map: self.force_map(), label: self.name().to_string() }
    }
}

/// LQR with integral action on the cart position (report 2.3: zero
/// steady-state error in x), tracking a reference.
#[derive(Debug, Clone, PartialEq)]
pub struct IntegralLqr {
    /// `[k_x, k_xdot, k_theta, k_thetadot, k_xi]`, u = -K [x - r, x_dot - r_dot, theta, theta_dot, xi]
    /// (the reference's rate fed forward: without it the cart lags a moving reference).
    pub k: [f64; 5],
    pub map: ForceMap,
    pub reference: crate::reference::Reference,
    pub period_s: f64,
    /// Integral of the position error, m s.
    pub xi_m_s: f64,
    pub steps: u64,
    pub label: String,
}

impl IntegralLqr {
    /// Designed on the report's model for `actuation`; Q weights x, x_dot,
    /// theta, theta_dot and the integral.
    pub fn design(
        p: &env_core::Profile,
        actuation: Actuation,
        q_diag: [f64; 5],
        map: ForceMap,
        reference: crate::reference::Reference,
    ) -> Option<Self> {
        let k = crate::lqr::design_integral(p, actuation, q_diag, 1.0)?;
        Some(IntegralLqr {
            k,
            map,
            reference,
            period_s: p.rig_constants().control_period_s,
            xi_m_s: 0.0,
            steps: 0,
            label: format!("lqr-integral-{}", actuation.as_str()),
        })
    }
}

impl Controller for IntegralLqr {
    fn command(&mut self, obs: &[f64; 4]) -> f64 {
        let t_s = self.steps as f64 * self.period_s;
        let e = obs[0] - self.reference.x_m(t_s);
        let z = [e, obs[1] - self.reference.rate_m_s(t_s), obs[2], obs[3], self.xi_m_s];
        let u: f64 = -(0..5).map(|i| self.k[i] * z[i]).sum::<f64>();
        self.xi_m_s += self.period_s * e;
        self.steps += 1;
        self.map.apply(u)
    }

    fn reset(&mut self) {
        self.xi_m_s = 0.0;
        self.steps = 0;
    }

    fn name(&self) -> String {
        self.label.clone()
    }
}

/// Energy-based swing-up that hands over to a balancing controller near upright.
///
/// The pendulum's energy about the pivot, E = J theta_dot^2 / 2 + m g l cos theta,
/// is m g l upright. Its rate is dE/dt = -m l cos(theta) theta_dot x_ddot: a cart
/// that accelerates along -sign(theta_dot cos theta) pumps energy in (Astrom-Furuta).
/// Commanding that acceleration directly drives the cart into the +-0.5 m soft limit
/// on this rig (its 5.3 N Coulomb friction makes any open force law drift), so the
/// pump is a *position* reference instead: the cart follows
/// x_ref = k ((E0 - E)/E0 + bias) theta_dot cos theta, clamped to +-`max_excursion_m`,
/// through a stiff PD servo with the rail's friction fed forward. At the pendulum's
/// frequency a position in phase with theta_dot cos theta is an acceleration against
/// it, which is the pump; the clamp bounds the cart by construction, and past E0 the
/// sign turns and the same law brakes. A pendulum at rest has theta_dot = 0, so a
/// small fixed offset (`start_nudge_m`) starts the swing while E is near the bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct EnergySwingUp {
    pub balance: StateFeedback,
    /// Reference excursion per unit of (energy error fraction x theta_dot cos theta), m s/rad.
    pub pump_m_s_per_rad: f64,
    /// Added to the energy error fraction, so that the pump keeps a little authority at E0.
    pub energy_bias: f64,
    /// Largest reference excursion, m (inside the 0.5 m soft limit).
    pub max_excursion_m: f64,
    /// Reference offset while the energy is within 3 % of hanging, m.
    pub start_nudge_m: f64,
    /// Cart servo: acceleration per metre and per m/s of error, 1/s^2 and 1/s.
    pub servo_per_s2: f64,
    pub servo_per_s: f64,
    /// Moving mass M + m (kg) and the rail friction fed forward (N, N s/m).
    pub moving_mass_kg: f64,
    pub coulomb_n: f64,
    pub viscous_n_s_per_m: f64,
    /// Hand over to `balance` when |theta| is below this, rad, ...
    pub catch_rad: f64,
    /// ... and the energy is within this fraction of the upright energy.
    pub catch_energy_fraction: f64,
    /// Pendulum constants: m g l (N m) and J = I_p + m l^2 (kg m^2).
    pub mgl_n_m: f64,
    pub pivot_inertia_kg_m2: f64,
    /// Force to command during the swing (the balance phase uses `balance.map`).
    pub map: ForceMap,
    /// Command per m/s of cart speed added to every command, in the command's
    /// unit: the voltage drive's back-EMF k_e / r, so that both phases drive
    /// a force as on the current drive (0 there: its current loop removes it).
    pub emf_per_m_s: f64,
    /// Largest swing force, N: the pump's gains were found on the current
    /// drive, whose 12 A limit holds the swing to 27 N.
    pub max_swing_force_n: f64,
    pub balancing: bool,
    pub label: String,
}

impl EnergySwingUp {
    /// Below this speed (m/s) the friction feed-forward takes the servo's sign, not the
    /// measured speed's (the encoder's speed is quantized to about 0.065 m/s).
    const STILL_M_S: f64 = 0.02;

    /// For `p`'s cart and pendulum, handing over to `balance`. The gains came from a
    /// random search on report-rig's SwingUp task (24 of 24 protocol starts, seeds 0-1).
    pub fn for_profile(p: &env_core::Profile, balance: StateFeedback, map: ForceMap) -> Self {
        use env_core::effects::kinds::{Coulomb, Viscous};
        use env_core::EffectId;
        let rc = p.rig_constants();
        let (m, l) = (rc.pendulum_mass_kg, rc.pendulum_length_m / 2.0);
        EnergySwingUp {
            pump_m_s_per_rad: 0.4,
            energy_bias: 0.04,
            max_excursion_m: 0.4,
            start_nudge_m: 0.19,
            servo_per_s2: 130.0,
            servo_per_s: 20.0,
            moving_mass_kg: rc.cart_mass_kg + m,
            coulomb_n: if p.is_on(EffectId::Coulomb) { p.values::<Coulomb>().coulomb_n } else { 0.0 },
            viscous_n_s_per_m: if p.is_on(EffectId::Viscous) { p.values::<Viscous>().rail_viscous_n_s_per_m } else { 0.0 },
            catch_rad: 0.4,
            catch_energy_fraction: 0.4,
            mgl_n_m: m * rc.gravity_m_s2 * l,
            pivot_inertia_kg_m2: m * l * l / 3.0 + m * l * l,
            map,
            emf_per_m_s: 0.0,
            max_swing_force_n: f64::INFINITY,
            balancing: false,
            label: format!("swingup+{}", balance.name()),
            balance,
        }
    }

    /// The swing phase's force, N: the pump's reference, the servo, the friction feed-forward.
    fn swing_force_n(&self, obs: &[f64; 4], th: f64, energy: f64) -> f64 {
        let (x, x_dot, th_dot) = (obs[0], obs[1], obs[3]);
        let error = (self.mgl_n_m - energy) / self.mgl_n_m + self.energy_bias;
        let nudge = if energy < -0.97 * self.mgl_n_m { self.start_nudge_m } else { 0.0 };
        let x_ref = (self.pump_m_s_per_rad * error * th_dot * th.cos() + nudge).clamp(-self.max_excursion_m, self.max_excursion_m);
        let accel = self.servo_per_s2 * (x_ref - x) - self.servo_per_s * x_dot;
        let moving = if x_dot.abs() > Self::STILL_M_S { x_dot } else { accel };
        self.moving_mass_kg * accel + self.coulomb_n * moving.signum() + self.viscous_n_s_per_m * x_dot
    }
}

impl Controller for EnergySwingUp {
    fn command(&mut self, obs: &[f64; 4]) -> f64 {
        let th = env_core::sensors::wrap_angle(obs[2]);
        let energy = 0.5 * self.pivot_inertia_kg_m2 * obs[3] * obs[3] + self.mgl_n_m * th.cos();
        // Catch only a pendulum that arrives near upright slowly (energy close
        // to the upright value); let go if it falls far out again.
        if th.abs() < self.catch_rad && (energy - self.mgl_n_m).abs() < self.catch_energy_fraction * self.mgl_n_m {
            self.balancing = true;
        } else if th.abs() > 2.0 * self.catch_rad {
            self.balancing = false;
        }
        let emf = self.emf_per_m_s * obs[1];
        if self.balancing {
            return self.balance.command(&[obs[0], obs[1], th, obs[3]]) + emf;
        }
        let force_n = self.swing_force_n(obs, th, energy).clamp(-self.max_swing_force_n, self.max_swing_force_n);
        self.map.apply(force_n) + emf
    }

    fn reset(&mut self) {
        self.balancing = false;
        self.balance.reset();
    }

    fn name(&self) -> String {
        self.label.clone()
    }
}
