//! The rigid body: cart and pendulum, full nonlinear equations (report eqs. 9, 10).
//!
//! Frame and signs as in report section 3.2: `x` is the cart position from the
//! track centre (m, positive to the right), `theta` the pendulum angle from
//! upright (rad), the centre of mass at `(x + l sin theta, l cos theta)`, and a
//! positive force pushes the cart towards `+x`. With rotor mass `gamma` carried
//! by the cart and pivot damping `B`:
//!
//! ```text
//! (M + m + gamma) x'' + m l cos(theta) theta'' = F + m l theta'^2 sin(theta)
//! m l cos(theta) x''  + (I_p + m l^2) theta''  = m g l sin(theta) - B theta'
//! ```

use crate::effects::kinds::*;
use crate::profile::{Actuation, Profile};

/// The true state of one rig.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    pub x_m: f64,
    pub x_dot_m_s: f64,
    pub theta_rad: f64,
    pub theta_dot_rad_s: f64,
}

impl State {
    pub fn to_array(self) -> [f64; 4] {
        [self.x_m, self.x_dot_m_s, self.theta_rad, self.theta_dot_rad_s]
    }

    pub fn from_array(a: [f64; 4]) -> Self {
        State { x_m: a[0], x_dot_m_s: a[1], theta_rad: a[2], theta_dot_rad_s: a[3] }
    }
}

/// Mass and geometry of cart and pendulum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Mass moved by the cart's equation: M + m + gamma (rotor), kg.
    pub mass_x_kg: f64,
    /// m l, kg m.
    pub ml_kg_m: f64,
    /// I_p + m l^2: pendulum inertia about the pivot, kg m^2.
    pub pivot_inertia_kg_m2: f64,
    /// m g l, N m.
    pub mgl_n_m: f64,
    /// Pivot damping B, N m s/rad (0 without `pivot_damping`).
    pub pivot_damping_n_m_s: f64,
    /// Dry friction torque of the pivot bearing, N m (0 without `pivot_coulomb`).
    pub pivot_coulomb_n_m: f64,
    /// Angular speed over which the dry torque rises to its level, rad/s.
    pub pivot_coulomb_speed_rad_s: f64,
    /// 1 / pivot_inertia_kg_m2 (0 without a pendulum): a multiplication in
    /// the stuck cart's substep where a division took a third of its time.
    pub(crate) inv_pivot_inertia_per_kg_m2: f64,
}

impl Body {
    /// Period of small swings of the hanging pendulum about a standing
    /// cart, s: what a rest check or an average over the swing must span.
    pub fn hanging_period_s(&self) -> f64 {
        2.0 * std::f64::consts::PI * (self.pivot_inertia_kg_m2 / self.mgl_n_m).sqrt()
    }

    /// `rotor_mass_kg` is the motor's inertia seen at the cart (0 in force mode).
    pub fn from_profile(p: &Profile, rotor_mass_kg: f64) -> Self {
        let m = p.rig_constants().pendulum_mass_kg;
        let l = p.rig_constants().pendulum_length_m / 2.0;
        // Report eq. 6: I_p = m l^2 / 3 about the centre of mass (a uniform rod).
        let i_p = m * l * l / 3.0;
        let rotor = if p.actuation == Actuation::Force { 0.0 } else { rotor_mass_kg };
        let pivot_dry = p.params::<PivotCoulomb>();
        let pivot_inertia_kg_m2 = i_p + m * l * l;
        Body {
            mass_x_kg: p.rig_constants().cart_mass_kg + m + rotor,
            ml_kg_m: m * l,
            pivot_inertia_kg_m2,
            inv_pivot_inertia_per_kg_m2: if pivot_inertia_kg_m2 > 0.0 { 1.0 / pivot_inertia_kg_m2 } else { 0.0 },
            mgl_n_m: m * p.rig_constants().gravity_m_s2 * l,
            pivot_damping_n_m_s: p.params::<PivotDamping>().pivot_damping_n_m_s_per_rad,
            pivot_coulomb_n_m: pivot_dry.pivot_coulomb_n_m,
            pivot_coulomb_speed_rad_s: pivot_dry.pivot_coulomb_speed_rad_s,
        }
    }

    /// Accelerations `(x'', theta'')` under horizontal force `force_n` on the
    /// cart (motor plus friction), solving the 2x2 mass matrix exactly.
    #[inline]
    pub fn accelerations(&self, theta_rad: f64, theta_dot: f64, force_n: f64) -> (f64, f64) {
        let (s, c) = sin_cos_memo(theta_rad);
        self.accelerations_sc(s, c, theta_dot, force_n)
    }

    /// [`Body::accelerations`] given sin and cos of the angle.
    #[inline]
    pub fn accelerations_sc(&self, s: f64, c: f64, theta_dot: f64, force_n: f64) -> (f64, f64) {
        let r_x = force_n + self.ml_kg_m * theta_dot * theta_dot * s;
        let r_t = self.mgl_n_m * s - self.pivot_friction_n_m(theta_dot);
        if self.pivot_inertia_kg_m2 <= 0.0 {
            // Cart alone (no pendulum): the angle equation is empty.
            return (r_x / self.mass_x_kg, 0.0);
        }
        let a12 = self.ml_kg_m * c;
        let det = self.mass_x_kg * self.pivot_inertia_kg_m2 - a12 * a12;
        let (num_x, num_t) = (r_x * self.pivot_inertia_kg_m2 - a12 * r_t, self.mass_x_kg * r_t - a12 * r_x);
        if reference_path() {
            return (num_x / det, num_t / det);
        }
        let inv_det = 1.0 / det;
        (num_x * inv_det, num_t * inv_det)
    }

    /// Whether the pivot bearing has its dry torque (`pivot_coulomb`); the
    /// one test of it, which the plain and the four-lane paths branch on too.
    #[inline]
    pub fn has_dry_pivot(&self) -> bool {
        self.pivot_coulomb_n_m > 0.0
    }

    /// Whether [`Body::accelerations_plain`] gives this body's
    /// accelerations: a pendulum on the cart, no dry torque at the pivot.
    #[inline]
    pub(crate) fn is_plain(&self) -> bool {
        self.pivot_inertia_kg_m2 > 0.0 && !self.has_dry_pivot()
    }

    /// [`Body::accelerations_sc`] off the reference path for a body that
    /// [`Body::is_plain`], the same operations in the same order without
    /// the per-call checks of effects the body has not got (three branches
    /// a stage, 20 stages a control period).
    #[inline(always)]
    pub(crate) fn accelerations_plain(&self, s: f64, c: f64, theta_dot: f64, force_n: f64) -> (f64, f64) {
        let r_x = force_n + self.ml_kg_m * theta_dot * theta_dot * s;
        // `+ 0.0`: the pivot's absent dry torque, kept so a zero's sign is the general path's
        let r_t = self.mgl_n_m * s - (self.pivot_damping_n_m_s * theta_dot + 0.0);
        let a12 = self.ml_kg_m * c;
        let det = self.mass_x_kg * self.pivot_inertia_kg_m2 - a12 * a12;
        let (num_x, num_t) = (r_x * self.pivot_inertia_kg_m2 - a12 * r_t, self.mass_x_kg * r_t - a12 * r_x);
        let inv_det = 1.0 / det;
        (num_x * inv_det, num_t * inv_det)
    }

    /// [`Body::pendulum_on_fixed_cart_s`] off the reference path for a body
    /// that [`Body::is_plain`]: the same operations without its checks.
    #[inline(always)]
    pub(crate) fn pendulum_on_fixed_cart_plain(&self, s: f64, theta_dot: f64) -> f64 {
        (self.mgl_n_m * s - (self.pivot_damping_n_m_s * theta_dot + 0.0)) * self.inv_pivot_inertia_per_kg_m2
    }

    /// Angular acceleration of the pendulum while the cart is held still,
    /// given sin of the angle.
    #[inline]
    pub fn pendulum_on_fixed_cart_s(&self, s: f64, theta_dot: f64) -> f64 {
        if self.pivot_inertia_kg_m2 <= 0.0 {
            return 0.0;
        }
        let torque = self.mgl_n_m * s - self.pivot_friction_n_m(theta_dot);
        if reference_path() {
            return torque / self.pivot_inertia_kg_m2;
        }
        torque * self.inv_pivot_inertia_per_kg_m2
    }

    /// Friction torque at the pivot, opposing `theta_dot`, N m: viscous
    /// (`pivot_damping`) plus the bearing's dry torque (`pivot_coulomb`).
    /// The dry torque is smoothed with tanh over a small speed: unlike the
    /// rail's, the pivot has no stick state of its own, which is the usual
    /// model of a ball bearing's friction at the speeds a pendulum swings.
    #[inline]
    pub fn pivot_friction_n_m(&self, theta_dot: f64) -> f64 {
        let dry = if self.has_dry_pivot() {
            self.pivot_coulomb_n_m * (theta_dot / self.pivot_coulomb_speed_rad_s).tanh()
        } else {
            0.0
        };
        self.pivot_damping_n_m_s * theta_dot + dry
    }

    /// Rail friction needed to keep the cart at rest under `drive_n`.
    #[inline]
    pub fn holding_friction_n(&self, theta_rad: f64, theta_dot: f64, drive_n: f64) -> f64 {
        let (s, c) = sin_cos_memo(theta_rad);
        let thdd = self.pendulum_on_fixed_cart_s(s, theta_dot);
        -(drive_n + self.ml_kg_m * theta_dot * theta_dot * s - self.ml_kg_m * c * thdd)
    }

    /// Total mechanical energy (kinetic + potential, zero at the pivot height), J.
    pub fn energy_j(&self, s: &State) -> f64 {
        let c = s.theta_rad.cos();
        0.5 * self.mass_x_kg * s.x_dot_m_s * s.x_dot_m_s
            + self.ml_kg_m * c * s.x_dot_m_s * s.theta_dot_rad_s
            + 0.5 * self.pivot_inertia_kg_m2 * s.theta_dot_rad_s * s.theta_dot_rad_s
            + self.mgl_n_m * c
    }

    /// Stops the cart dead at a rail end. The impulse acts on `x` only, so the
    /// pendulum's generalized momentum `m l cos(theta) x' + (I_p + m l^2) theta'`
    /// is conserved through it.
    pub fn stop_cart(&self, s: &mut State) {
        if self.pivot_inertia_kg_m2 > 0.0 {
            s.theta_dot_rad_s += self.ml_kg_m * s.theta_rad.cos() * s.x_dot_m_s / self.pivot_inertia_kg_m2;
        }
        s.x_dot_m_s = 0.0;
    }
}

/// One classical Runge-Kutta step of `f` over `h`.
///
/// `f(state, sin theta, cos theta)` returns `(x'', theta'')`. The sine and
/// cosine of the stage angles are rotated from those of the step's start
/// ([`sin_cos_near`]) instead of being recomputed: four trigonometric pairs a
/// step become one, which is most of the cost of a step.
#[inline]
pub fn rk4(s: State, h: f64, f: impl Fn(&State, f64, f64) -> (f64, f64)) -> State {
    if reference_path() {
        rk4_on::<true>(s, h, f)
    } else {
        rk4_on::<false>(s, h, f)
    }
}

/// [`rk4`] on the reference path (`REFERENCE`) or the fast one, decided by
/// the caller: the thread's flag is read once a step instead of at every
/// stage's rotation (five reads a step before).
#[inline]
pub(crate) fn rk4_on<const REFERENCE: bool>(s: State, h: f64, f: impl Fn(&State, f64, f64) -> (f64, f64)) -> State {
    let (s0, c0) = sin_cos_memo(s.theta_rad);
    let deriv = |z: &State, (sn, cs): (f64, f64)| {
        let (xdd, thdd) = f(z, sn, cs);
        [z.x_dot_m_s, xdd, z.theta_dot_rad_s, thdd]
    };
    let add = |z: &State, k: &[f64; 4], a: f64| State {
        x_m: z.x_m + a * k[0],
        x_dot_m_s: z.x_dot_m_s + a * k[1],
        theta_rad: z.theta_rad + a * k[2],
        theta_dot_rad_s: z.theta_dot_rad_s + a * k[3],
    };
    let k1 = deriv(&s, (s0, c0));
    let z2 = add(&s, &k1, 0.5 * h);
    let k2 = deriv(&z2, sin_cos_near_on::<REFERENCE>(s0, c0, z2.theta_rad - s.theta_rad, z2.theta_rad));
    let z3 = add(&s, &k2, 0.5 * h);
    let k3 = deriv(&z3, sin_cos_near_on::<REFERENCE>(s0, c0, z3.theta_rad - s.theta_rad, z3.theta_rad));
    let z4 = add(&s, &k3, h);
    let k4 = deriv(&z4, sin_cos_near_on::<REFERENCE>(s0, c0, z4.theta_rad - s.theta_rad, z4.theta_rad));
    let mut k = [0.0; 4];
    if REFERENCE {
        for i in 0..4 {
            k[i] = (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0;
        }
    } else {
        for i in 0..4 {
            k[i] = (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) * (1.0 / 6.0);
        }
    }
    let end = add(&s, &k, h);
    // The next substep starts here: rotate its trigonometry from this
    // step's start too, instead of a library call (and the next period's
    // first substep, from the env's `EnvSlot::trig_memory`).
    let (se, ce) = sin_cos_near_on::<REFERENCE>(s0, c0, end.theta_rad - s.theta_rad, end.theta_rad);
    LAST_SIN_COS.with(|m| m.set((end.theta_rad, se, ce)));
    end
}

thread_local! {
    /// The last angle whose sine and cosine were taken on this thread.
    static LAST_SIN_COS: std::cell::Cell<(f64, f64, f64)> = const { std::cell::Cell::new((f64::NAN, 0.0, 0.0)) };
}

/// `theta.sin_cos()`, remembered for the last angle: a substep takes the
/// stick test's and the integrator's trigonometry at the same angle, and
/// the next substep starts where this one ended ([`rk4`] leaves its end
/// angle's values, rotated from its start). A NaN angle never matches and
/// is always recomputed.
#[inline]
pub fn sin_cos_memo(theta: f64) -> (f64, f64) {
    LAST_SIN_COS.with(|m| {
        let (t, s, c) = m.get();
        if t == theta {
            return (s, c);
        }
        let (s, c) = theta.sin_cos();
        m.set((theta, s, c));
        (s, c)
    })
}

/// sin and cos of `theta = theta0 + d`, from `(sin theta0, cos theta0)`, by
/// the angle-addition formulas with Taylor series of the small `d` (exact to
/// rounding for |d| <= 0.05 rad: the first dropped terms are below 1e-20).
/// Larger `d` falls back to the library on `theta`.
///
/// The series are in Horner form with precomputed coefficients: no
/// division, which took most of the rotation's time (nine dependent
/// divisions a call before). The values differ from the library's in the
/// last bit or two; [`reference_path`] switches a thread back to the
/// library everywhere, which the tests use as the reference.
#[inline]
pub fn sin_cos_near(s0: f64, c0: f64, d: f64, theta: f64) -> (f64, f64) {
    if reference_path() {
        return theta.sin_cos();
    }
    sin_cos_near_on::<false>(s0, c0, d, theta)
}

/// [`sin_cos_near`] with the reference path decided by the caller.
#[inline(always)]
fn sin_cos_near_on<const REFERENCE: bool>(s0: f64, c0: f64, d: f64, theta: f64) -> (f64, f64) {
    if d.abs() > LONG_SERIES_RAD || REFERENCE {
        return theta.sin_cos();
    }
    // A substep's stage angles are usually within a few mrad of its start:
    // there the series stop at d^5 and d^6 (the next terms are below 1e-21).
    let (sd, cd) = if d.abs() < SHORT_SERIES_RAD { short_series(d) } else { long_series(d) };
    (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
}

/// Below this angle step the rotation's short series are exact to rounding.
pub(crate) const SHORT_SERIES_RAD: f64 = 0.003;
/// Beyond this angle step the rotation takes the library's sine and cosine.
pub(crate) const LONG_SERIES_RAD: f64 = 0.05;

/// `(sin d, cos d)` by their Taylor series to d^5 and d^6, for |d| below
/// [`SHORT_SERIES_RAD`]. The four-lane rotation (`crate::lanes`) writes
/// the same Horner forms lane-wise with these coefficients; the two must
/// agree bit for bit.
#[inline(always)]
pub(crate) fn short_series(d: f64) -> (f64, f64) {
    let d2 = d * d;
    (d - d * d2 * (S3 - d2 * S5), 1.0 - d2 * (0.5 - d2 * (C4 - d2 * C6)))
}

/// `(sin d, cos d)` by their Taylor series to d^9 and d^10, for |d| up to [`LONG_SERIES_RAD`].
#[inline(always)]
pub(crate) fn long_series(d: f64) -> (f64, f64) {
    let d2 = d * d;
    (
        d - d * d2 * (S3 - d2 * (S5 - d2 * (S7 - d2 * S9))),
        1.0 - d2 * (0.5 - d2 * (C4 - d2 * (C6 - d2 * (C8 - d2 * C10)))),
    )
}

pub(crate) const S3: f64 = 1.0 / 6.0;
pub(crate) const S5: f64 = 1.0 / 120.0;
pub(crate) const S7: f64 = 1.0 / 5040.0;
pub(crate) const S9: f64 = 1.0 / 362_880.0;
pub(crate) const C4: f64 = 1.0 / 24.0;
pub(crate) const C6: f64 = 1.0 / 720.0;
pub(crate) const C8: f64 = 1.0 / 40_320.0;
pub(crate) const C10: f64 = 1.0 / 3_628_800.0;

/// This thread's remembered `(angle, sin, cos)` ([`sin_cos_memo`]): the
/// four-lane path (`crate::lanes`) hands a lane's memory to the scalar path
/// and back, so that a lane sees what a lone env would.
#[inline]
pub(crate) fn sin_cos_memory() -> (f64, f64, f64) {
    LAST_SIN_COS.with(|m| m.get())
}

/// Sets this thread's remembered `(angle, sin, cos)` (see [`sin_cos_memory`]).
#[inline]
pub(crate) fn set_sin_cos_memory(memory: (f64, f64, f64)) {
    LAST_SIN_COS.with(|m| m.set(memory));
}

thread_local! {
    static REFERENCE_PATH: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether this thread runs the reference path (see [`with_reference_path`]).
#[inline]
pub fn reference_path() -> bool {
    REFERENCE_PATH.with(|r| r.get())
}

/// Runs `f` on this thread's reference path: the scalar arithmetic the fast
/// one replaced (the library's sine and cosine at every stage angle, true
/// divisions by the mass matrix's determinant, the pivot inertia and 6),
/// which the tests hold the fast path to. Only this thread is affected, so
/// run a batch below its parallel threshold.
pub fn with_reference_path<T>(f: impl FnOnce() -> T) -> T {
    let before = REFERENCE_PATH.with(|r| r.replace(true));
    let out = f();
    REFERENCE_PATH.with(|r| r.set(before));
    out
}
