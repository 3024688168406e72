//! Controllers that turn an observation into an amplifier command.

use env_core::Actuation;

/// A policy over the measured observation `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
pub trait Controller: Send {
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
}

impl ForceMap {
    /// The report's k_F = 0.4392 A/N.
    pub const REPORT_IDEAL: ForceMap = ForceMap::Ideal { amps_per_newton: 0.4392 };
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
