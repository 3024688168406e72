//! Policies made from another: with another operating range, or balancing
//! about a moving set-point.

use crate::check::{above, within, MAX_SECONDS};
use crate::error::Result;
use crate::policy::interface::Policy;

/// A policy with another operating range (`deploy --angle-range`). All
/// else is the inner policy's, `act_at` (a time-dependent task) and
/// `answer_was_late` (a late answer is a missed deadline) included.
pub struct WithRange {
    pub inner: Box<dyn Policy>,
    pub range_rad: f64,
}

impl WithRange {
    /// `inner` with the operating range `range_rad`, finite and in (0, pi]
    /// (a pendulum past pi is on its way down), or an error naming `field`.
    pub fn checked(inner: Box<dyn Policy>, field: &str, range_rad: f64) -> Result<WithRange> {
        let range_rad = above(field, range_rad, 0.0, std::f64::consts::PI, "rad")?;
        Ok(WithRange { inner, range_rad })
    }
}

impl Policy for WithRange {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        self.inner.act(obs)
    }
    fn act_at(&mut self, obs: &[f64; 4], t_s: f64) -> f64 {
        self.inner.act_at(obs, t_s)
    }
    fn answer_was_late(&self) -> bool {
        self.inner.answer_was_late()
    }
    fn reset(&mut self) {
        self.inner.reset()
    }
    fn name(&self) -> String {
        self.inner.name()
    }
    fn operating_range_rad(&self) -> f64 {
        self.range_rad
    }
}

/// A policy balancing about a moving cart set-point (`deploy --track-sine`):
/// the inner policy sees the cart's position and velocity errors against
/// the reference, x - x_ref(t) and x_dot - dx_ref/dt(t), in place of x and
/// x_dot. Why: a balancing log with taps alone keeps the pendulum's swing
/// rate near 0.08 rad/s, and torques that grow with it (pivot damping) show
/// in no log of that kind; tracking a sine of 0.15 m every 1.5 s swings it
/// at ~0.5 rad/s (`sysid`'s README). The reference is env-core's, the one
/// the Track task and an exported Track policy use, its amplitude ramped
/// in over the first period ([`env_core::Reference::ramped_in`]).
pub struct Tracking {
    pub inner: Box<dyn Policy>,
    pub reference: env_core::Reference,
}

impl Tracking {
    /// The inner policy tracking `amplitude_m sin(2 pi t / period_s)`; each
    /// number finite and in range ([`env_core::task::TRACK_SINE_MAX_AMPLITUDE_M`],
    /// [`env_core::task::TRACK_SINE_MIN_PERIOD_S`]), or an error naming `field`.
    pub fn new(inner: Box<dyn Policy>, field: &str, amplitude_m: f64, period_s: f64) -> Result<Tracking> {
        let amplitude_m = above(&format!("{field} amplitude"), amplitude_m, 0.0, env_core::task::TRACK_SINE_MAX_AMPLITUDE_M, "m")?;
        let period_s = within(&format!("{field} period"), period_s, env_core::task::TRACK_SINE_MIN_PERIOD_S, MAX_SECONDS, "s")?;
        Ok(Tracking { inner, reference: env_core::Reference { amplitude_m, period_s } })
    }

    /// The set-point x_ref (m) and its rate (m/s) at `t_s`: the sine ramped
    /// in over its first period ([`env_core::Reference::ramped_in`]).
    pub fn set_point_at(&self, t_s: f64) -> (f64, f64) {
        self.reference.ramped_in(t_s)
    }

    /// The observation the inner policy sees at `t_s`.
    pub fn error_at(&self, obs: &[f64; 4], t_s: f64) -> [f64; 4] {
        let (x_ref, v_ref) = self.set_point_at(t_s);
        [obs[0] - x_ref, obs[1] - v_ref, obs[2], obs[3]]
    }
}

impl Policy for Tracking {
    /// Without a time, at t = 0 (the loop calls [`Policy::act_at`]).
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        self.act_at(obs, 0.0)
    }
    fn act_at(&mut self, obs: &[f64; 4], t_s: f64) -> f64 {
        let error = self.error_at(obs, t_s);
        self.inner.act_at(&error, t_s)
    }
    fn answer_was_late(&self) -> bool {
        self.inner.answer_was_late()
    }
    fn reset(&mut self) {
        self.inner.reset()
    }
    fn name(&self) -> String {
        format!("{} tracking {} m every {} s", self.inner.name(), self.reference.amplitude_m, self.reference.period_s)
    }
    fn operating_range_rad(&self) -> f64 {
        self.inner.operating_range_rad()
    }
}
