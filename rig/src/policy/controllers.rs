//! The designed controllers of `baselines` as policies, by their
//! command-line names.

use baselines::controllers::{Controller, ReportCase};

use crate::error::{Error, Result};
use crate::policy::interface::Policy;

/// A `baselines` controller as a policy.
pub struct ControllerPolicy {
    pub controller: Box<dyn Controller>,
    pub range_rad: f64,
}

impl Policy for ControllerPolicy {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        self.controller.command(obs)
    }
    fn reset(&mut self) {
        self.controller.reset()
    }
    fn name(&self) -> String {
        self.controller.name()
    }
    fn operating_range_rad(&self) -> f64 {
        self.range_rad
    }
}

/// The operating range of the report's balancing LQR, rad (about 29 deg).
pub const LQR_RANGE_RAD: f64 = 0.5;

/// A policy by its command-line name: `lqr` is the report's best controller
/// (Table 7, current drive, dead-zone compensated); the Table 7 case names
/// (`lqr-current-filtered`, ...) pick the others.
pub fn policy_by_name(name: &str) -> Result<Box<dyn Policy>> {
    let case = if name == "lqr" {
        ReportCase::CurrentDeadZone
    } else {
        *ReportCase::ALL.iter().find(|c| c.name() == name).ok_or_else(|| {
            let names: Vec<_> = ReportCase::ALL.iter().map(|c| c.name()).collect();
            Error::Policy(format!("unknown policy `{name}`: expected lqr or one of {}", names.join(", ")))
        })?
    };
    Ok(Box::new(ControllerPolicy { controller: Box::new(case.controller()), range_rad: LQR_RANGE_RAD }))
}
