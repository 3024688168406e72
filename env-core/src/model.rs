//! The compiled model: a profile turned into the coefficients the step loop
//! uses, and the physics of one integration substep.

use crate::actuator::{Amplifier, Drive};
use crate::dynamics::{reference_path, rk4, rk4_on, Body, State};
use crate::effects::kinds::*;
use crate::error::ConfigError;
use crate::friction::RailFriction;
use crate::profile::{Actuation, Profile};
use crate::sensors::Sensors;

/// Friction switches (stick, slip, reversal) resolved exactly within one substep.
const MAX_SWITCHES_PER_SUBSTEP: usize = 6;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Model {
    pub actuation: Actuation,
    pub amp: Amplifier,
    pub drive: Drive,
    pub body: Body,
    pub friction: RailFriction,
    pub sensors: Sensors,
    /// The switch cuts the motor while |x| >= this; infinite without `soft_limit`.
    pub soft_limit_m: f64,
    /// Hard stops at the rail ends.
    pub rail_half_length_m: f64,
    /// Control period Ts, s.
    pub period_s: f64,
    /// Integration substeps per control period.
    pub substeps: usize,
}

impl Model {
    /// Compiles a profile (validating it first).
    pub fn from_profile(p: &Profile) -> Result<Model, ConfigError> {
        p.validate()?;
        let drive = Drive::from_profile(p);
        Ok(Model {
            actuation: p.actuation,
            amp: Amplifier::from_profile(p),
            drive,
            body: Body::from_profile(p, drive.rotor_mass_kg),
            friction: RailFriction::from_profile(p),
            sensors: Sensors::from_profile(p),
            soft_limit_m: p.params::<SoftLimit>().soft_limit_m,
            rail_half_length_m: p.rig_constants().rail_half_length_m,
            period_s: p.rig_constants().control_period_s,
            substeps: p.rig_constants().substeps as usize,
        })
    }

    /// Substep length, s.
    pub fn substep_s(&self) -> f64 {
        self.period_s / self.substeps as f64
    }

    /// Whether the soft-limit switch lets the motor run at position `x_m`.
    #[inline]
    pub fn motor_enabled(&self, x_m: f64) -> bool {
        x_m.abs() < self.soft_limit_m
    }

    /// Accelerations while sliding in direction `sign` (0 when there is no
    /// dry friction), with amplifier output `u`.
    #[inline]
    pub fn sliding_accelerations(&self, s: &State, u: f64, sign: f64) -> (f64, f64) {
        let f = self.drive.force_n(u, s.x_dot_m_s) + self.friction.sliding_n(sign, s.x_dot_m_s);
        self.body.accelerations(s.theta_rad, s.theta_dot_rad_s, f)
    }

    /// Advances the rigid body by `h_s` under amplifier output `u` held
    /// constant, with stick-slip and the rail ends.
    ///
    /// When the cart's velocity crosses zero inside the step, the step is cut
    /// at the crossing (located by linear interpolation of the velocity), the
    /// cart is put at rest there, and the rest of the step starts again from
    /// the stick test. This keeps stick-slip accurate to the substep's order
    /// instead of losing a fraction of a substep at every reversal.
    #[inline(always)]
    pub fn substep(&self, s: State, u: f64, h_s: f64) -> State {
        let end = self.rail_half_length_m;
        if s.x_m.abs() >= end {
            return self.from_rail_end(s, u, h_s);
        }
        let next = self.substep_on_rail(s, u, h_s);
        if next.x_m.abs() <= end {
            return next;
        }
        // The cart reaches the end inside the substep: stop it there (located
        // on x like a velocity zero is on x_dot, so the stop converges at
        // second order, not first), then run the rest of the substep.
        let tau = h_s * (end - s.x_m.abs()) / (next.x_m.abs() - s.x_m.abs());
        let hit = self.at_rail_end(self.substep_on_rail(s, u, tau));
        self.from_rail_end(hit, u, h_s - tau)
    }

    /// A substep from against an end stop: while the stop has to push the
    /// cart inwards to hold it (the drive and the pendulum press it
    /// outwards), the cart stays there and the pendulum swings on a fixed
    /// pivot; otherwise the cart leaves the end.
    fn from_rail_end(&self, s: State, u: f64, h_s: f64) -> State {
        let out = s.x_m.signum();
        let hold = self.body.holding_friction_n(s.theta_rad, s.theta_dot_rad_s, self.drive.force_n(u, 0.0));
        if s.x_dot_m_s * out >= 0.0 && hold * out <= 0.0 {
            return self.stuck_substep(self.at_rail_end(s), h_s);
        }
        let next = self.substep_on_rail(s, u, h_s);
        if next.x_m.abs() > self.rail_half_length_m {
            self.at_rail_end(next)
        } else {
            next
        }
    }

    /// The cart clamped to the rail's end and stopped (the pendulum keeps
    /// its momentum about the pivot).
    fn at_rail_end(&self, s: State) -> State {
        let mut s = s;
        s.x_m = s.x_m.clamp(-self.rail_half_length_m, self.rail_half_length_m);
        self.body.stop_cart(&mut s);
        s
    }

    /// One substep between the rail's ends (stick-slip events located).
    fn substep_on_rail(&self, s: State, u: f64, h_s: f64) -> State {
        if h_s <= 1e-9 * h_s {
            return s;
        }
        // Most substeps end in their first pass: they return before the
        // loop (its bookkeeping was 4 % of one env's instructions).
        let (mut s, used) = self.slide_or_stick(s, u, h_s, MAX_SWITCHES_PER_SUBSTEP > 1);
        if used == h_s {
            return s;
        }
        let mut left = h_s - used;
        // Each pass either finishes the step or ends at a velocity zero or a
        // breakaway. A cart switches at most a few times per substep, so after
        // a few cut passes the last one takes all the time that is left.
        for pass in 1..MAX_SWITCHES_PER_SUBSTEP {
            if left <= 1e-9 * h_s {
                break;
            }
            let (next, used) = self.slide_or_stick(s, u, left, pass + 1 < MAX_SWITCHES_PER_SUBSTEP);
            s = next;
            left -= used;
        }
        s
    }

    /// Integrates up to `h_s`, stopping early at a velocity zero; returns the
    /// new state and the time used.
    fn slide_or_stick(&self, s: State, u: f64, h_s: f64, may_cut: bool) -> (State, f64) {
        let dry = self.friction.has_dry();
        let sign = if dry && s.x_dot_m_s == 0.0 {
            let hold = self.body.holding_friction_n(s.theta_rad, s.theta_dot_rad_s, self.drive.force_n(u, 0.0));
            match self.friction.breaks_away(hold) {
                None if may_cut => return self.stay_stuck(s, u, hold, h_s),
                None => return (self.stuck_substep(s, h_s), h_s),
                Some(dir) => dir,
            }
        } else if dry {
            s.x_dot_m_s.signum()
        } else {
            0.0
        };
        let f = |z: &State, sn: f64, cs: f64| {
            let force = self.drive.force_n(u, z.x_dot_m_s) + self.friction.sliding_n(sign, z.x_dot_m_s);
            self.body.accelerations_sc(sn, cs, z.theta_dot_rad_s, force)
        };
        // The default profile's rig (a pendulum, no pivot dry torque, no
        // Stribeck fall) off the reference path takes the same arithmetic
        // without its per-stage checks: 10 % of one env's instructions.
        let next = if self.body.is_plain() && !self.friction.has_stribeck() && !reference_path() {
            let plain = |z: &State, sn: f64, cs: f64| {
                let force = self.drive.force_n(u, z.x_dot_m_s) + self.friction.sliding_flat_n(sign, z.x_dot_m_s);
                self.body.accelerations_plain(sn, cs, z.theta_dot_rad_s, force)
            };
            rk4_on::<false>(s, h_s, plain)
        } else {
            rk4(s, h_s, f)
        };
        if !(dry && next.x_dot_m_s * sign < 0.0) {
            return (next, h_s);
        }
        if !may_cut {
            let mut at_rest = next;
            at_rest.x_dot_m_s = 0.0;
            return (at_rest, h_s);
        }
        // Velocity crossed zero: cut the step there; friction holds the cart
        // at rest until the stick test says otherwise.
        let v0 = s.x_dot_m_s;
        let tau = if v0 == 0.0 { h_s } else { h_s * v0 / (v0 - next.x_dot_m_s) };
        let mut at_rest = rk4(s, tau, f);
        at_rest.x_dot_m_s = 0.0;
        (at_rest, tau)
    }

    /// Keeps a stuck cart at rest for up to `h_s`, stopping early where the
    /// swinging pendulum raises the holding force past breakaway (located by
    /// linear interpolation), so breakaway is not delayed to the next substep.
    fn stay_stuck(&self, s: State, u: f64, hold0: f64, h_s: f64) -> (State, f64) {
        let next = self.stuck_substep(s, h_s);
        let drive = self.drive.force_n(u, 0.0);
        let hold1 = self.body.holding_friction_n(next.theta_rad, next.theta_dot_rad_s, drive);
        let (g0, g1) = (hold0.abs() - self.friction.breakaway_n, hold1.abs() - self.friction.breakaway_n);
        if g1 <= 0.0 || g0 >= 0.0 {
            return (next, h_s);
        }
        let tau = h_s * (-g0) / (g1 - g0);
        (self.stuck_substep(s, tau), tau)
    }

    /// The cart is held by static friction: only the pendulum moves, the cart
    /// position and velocity stay exactly as they are.
    fn stuck_substep(&self, s: State, h_s: f64) -> State {
        // As in `slide_or_stick`: the default rig skips the checks of effects it has not got.
        let mut next = if self.body.is_plain() && !reference_path() {
            rk4_on::<false>(s, h_s, |z, sn, _| (0.0, self.body.pendulum_on_fixed_cart_plain(sn, z.theta_dot_rad_s)))
        } else {
            rk4(s, h_s, |z, sn, _| (0.0, self.body.pendulum_on_fixed_cart_s(sn, z.theta_dot_rad_s)))
        };
        next.x_m = s.x_m;
        next.x_dot_m_s = 0.0;
        next
    }
}

#[cfg(test)]
mod tests {
    use super::Model;
    use crate::effects::EffectId;
    use crate::profile::Profile;

    /// The plain derivatives (`Body::accelerations_plain` with
    /// `RailFriction::sliding_flat_n`, and the stuck cart's
    /// `Body::pendulum_on_fixed_cart_plain`) are the general ones bit for bit, with
    /// and without pivot damping, across angles, speeds, commands and both
    /// sliding directions; and rigs that have the skipped effects are not plain.
    #[test]
    fn the_plain_derivative_is_the_general_one_bit_for_bit() {
        let mut damped = Profile::report_rig();
        damped.set_on(EffectId::PivotDamping, true);
        for p in [Profile::report_rig(), damped] {
            let m = Model::from_profile(&p).unwrap();
            assert!(m.body.is_plain() && !m.friction.has_stribeck());
            for k in 0..4000 {
                let theta = -3.5 + 7.0 * ((k * 37 % 4000) as f64 / 4000.0);
                let (thd, xd, u) = (((k % 17) as f64 - 8.0) * 0.7, ((k % 11) as f64 - 5.0) * 0.13, ((k % 7) as f64 - 3.0) * 4.1);
                let sign = [-1.0, 0.0, 1.0][k % 3];
                let (sn, cs) = theta.sin_cos();
                let general = m.drive.force_n(u, xd) + m.friction.sliding_n(sign, xd);
                let flat = m.drive.force_n(u, xd) + m.friction.sliding_flat_n(sign, xd);
                assert_eq!(general.to_bits(), flat.to_bits());
                let (a, b) = (m.body.accelerations_sc(sn, cs, thd, general), m.body.accelerations_plain(sn, cs, thd, flat));
                assert_eq!((a.0.to_bits(), a.1.to_bits()), (b.0.to_bits(), b.1.to_bits()), "theta {theta} thd {thd} xd {xd} u {u}");
                let (held, held_plain) = (m.body.pendulum_on_fixed_cart_s(sn, thd), m.body.pendulum_on_fixed_cart_plain(sn, thd));
                assert_eq!(held.to_bits(), held_plain.to_bits(), "stuck cart: theta {theta} thd {thd}");
            }
        }
        let mut dry_pivot = Profile::report_rig();
        dry_pivot.set_on(EffectId::PivotCoulomb, true);
        assert!(!Model::from_profile(&dry_pivot).unwrap().body.is_plain());
        let mut stribeck = Profile::report_rig();
        stribeck.set_on(EffectId::Stribeck, true);
        assert!(Model::from_profile(&stribeck).unwrap().friction.has_stribeck());
    }
}
