//! What the host loop asks for a command: the [`Policy`] trait.
//!
//! A Rust controller from `baselines` is wrapped by `ControllerPolicy`; an
//! exported network by `MlpPolicy`; a Python callable (a stable-baselines3
//! model's `predict`) plugs in by implementing the same trait in the Python
//! bindings.

pub trait Policy: Send {
    /// The amplifier command (A or V) for a measured observation
    /// `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
    fn act(&mut self, obs: &[f64; 4]) -> f64;
    /// The same, told the run's time `t_s` (s since the first cycle, by
    /// the schedule): for policies whose task depends on time (a tracking
    /// reference). The loop calls this one.
    fn act_at(&mut self, obs: &[f64; 4], _t_s: f64) -> f64 {
        self.act(obs)
    }
    /// Whether the last `act` gave no answer of its own in time (it held
    /// its previous command): the loop counts that cycle as a missed deadline.
    fn answer_was_late(&self) -> bool {
        false
    }
    /// Called once before the first cycle of a run.
    fn reset(&mut self) {}
    fn name(&self) -> String;
    /// The run stops when |theta| leaves this range (rad): the policy was
    /// not made for angles beyond it.
    fn operating_range_rad(&self) -> f64;
}
