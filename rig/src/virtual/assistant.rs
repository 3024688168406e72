//! The person at the rig between runs: lifts a fallen pendulum, pushes a
//! stranded cart back inside the soft limit.

use env_core::Batch;

use crate::error::Result;

/// Where the assistant lets go of the pendulum, rad.
pub const ASSIST_LIFT_RAD: f64 = 0.02;

/// How long a cart stands stranded beyond a switch before the assistant
/// pushes it back, s.
pub const ASSIST_PUSH_AFTER_S: f64 = 1.0;

/// The person at the rig between runs (`FaultPlan::assist_after_s`).
#[derive(Default)]
pub(crate) struct Assistant {
    /// Ticks since the motor was last enabled.
    disabled_ticks: u64,
    /// Ticks the cart has stood beyond the soft limit (the switch cut the motor).
    stranded_ticks: u64,
}

impl Assistant {
    /// One tick of the assistant; returns whether it set the state.
    pub(crate) fn step(&mut self, batch: &mut Batch, model: &env_core::Model, enabled: bool, after_s: f64) -> Result<bool> {
        let after = (after_s / model.period_s).round().max(1.0) as u64;
        let push_after = (ASSIST_PUSH_AFTER_S / model.period_s).round() as u64;
        let s = batch.state(0);
        self.disabled_ticks = if enabled { 0 } else { self.disabled_ticks + 1 };
        let stranded = !model.motor_enabled(s.x_m) && s.x_dot_m_s.abs() < 1e-3;
        self.stranded_ticks = if stranded { self.stranded_ticks + 1 } else { 0 };
        if self.stranded_ticks >= push_after {
            // Push the cart back inside the soft limit by hand: the motor
            // cannot drive it back from beyond the switch.
            let x_m = s.x_m.signum() * (model.soft_limit_m - 0.05).max(0.0);
            batch.set_state(0, env_core::State { x_m, x_dot_m_s: 0.0, ..s })?;
            self.stranded_ticks = 0;
            return Ok(true);
        } else if self.disabled_ticks >= after && s.theta_rad.abs() > 0.05 {
            // Lift the pendulum and let go of it still, a little off upright
            // (no hand finds the unstable equilibrium exactly).
            batch.set_state(0, env_core::State { theta_rad: ASSIST_LIFT_RAD, theta_dot_rad_s: 0.0, ..s })?;
            self.disabled_ticks = 0;
            return Ok(true);
        }
        Ok(false)
    }
}
