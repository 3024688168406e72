//! Rail friction with true stick-slip (report eq. 47), and its Stribeck form.
//!
//! The cart is either stuck (velocity exactly zero) or sliding. A stuck cart
//! stays stuck while the friction needed to hold it is within breakaway;
//! a sliding cart whose velocity crosses zero is set to exactly zero and
//! re-tested. Velocity zero is thus a state, not a sign flip, so the model
//! neither chatters nor creeps.

use crate::effects::kinds::*;
use crate::effects::EffectId;
use crate::profile::Profile;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RailFriction {
    /// Rail viscous coefficient, N s/m (0 without `viscous`).
    pub viscous_n_s_per_m: f64,
    /// Sliding (Coulomb) friction level, N (0 without `coulomb`).
    pub coulomb_n: f64,
    /// Largest friction a stuck cart can hold, N (`coulomb_n` without `stiction`).
    pub breakaway_n: f64,
    /// Stribeck speed, m/s; 0 means friction drops straight to Coulomb.
    pub stribeck_velocity_m_s: f64,
}

impl RailFriction {
    pub fn from_profile(p: &Profile) -> Self {
        let coulomb_n = p.params::<Coulomb>().coulomb_n;
        // Without stiction the cart breaks away at the sliding level, and
        // the Stribeck fall from breakaway to Coulomb has nothing to fall from.
        let stiction = p.is_on(EffectId::Stiction);
        RailFriction {
            viscous_n_s_per_m: p.params::<Viscous>().rail_viscous_n_s_per_m,
            coulomb_n,
            breakaway_n: if stiction { p.params::<Stiction>().breakaway_n } else { coulomb_n },
            stribeck_velocity_m_s: if stiction { p.params::<Stribeck>().stribeck_velocity_m_s } else { 0.0 },
        }
    }

    /// Is there any dry friction, so that standing still is a state of its own?
    #[inline]
    pub fn has_dry(&self) -> bool {
        self.breakaway_n > 0.0
    }

    /// Whether the dry friction falls from breakaway to Coulomb with speed
    /// (the Stribeck curve); the one test of it, which the plain and the
    /// four-lane paths branch on too.
    #[inline]
    pub fn has_stribeck(&self) -> bool {
        self.stribeck_velocity_m_s > 0.0
    }

    /// Magnitude of the dry friction while sliding at speed `speed_m_s >= 0`.
    #[inline]
    pub fn dry_n(&self, speed_m_s: f64) -> f64 {
        if self.has_stribeck() {
            let r = speed_m_s / self.stribeck_velocity_m_s;
            self.coulomb_n + (self.breakaway_n - self.coulomb_n) * (-r * r).exp()
        } else {
            self.coulomb_n
        }
    }

    /// Friction force while sliding in direction `sign` (+1 or -1) at `x_dot`.
    #[inline]
    pub fn sliding_n(&self, sign: f64, x_dot_m_s: f64) -> f64 {
        -sign * self.dry_n(x_dot_m_s.abs()) - self.viscous_n_s_per_m * x_dot_m_s
    }

    /// [`RailFriction::sliding_n`] without [`RailFriction::has_stribeck`]:
    /// the same operations without the test.
    #[inline(always)]
    pub(crate) fn sliding_flat_n(&self, sign: f64, x_dot_m_s: f64) -> f64 {
        -sign * self.coulomb_n - self.viscous_n_s_per_m * x_dot_m_s
    }

    /// For a cart at rest that would need `hold_n` of friction to stay at
    /// rest: `None` if friction holds it, else the direction it slides.
    #[inline]
    pub fn breaks_away(&self, hold_n: f64) -> Option<f64> {
        if hold_n.abs() <= self.breakaway_n {
            None
        } else {
            // Friction would have to push along -net; the cart moves along net.
            Some(-hold_n.signum())
        }
    }
}
