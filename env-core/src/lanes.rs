//! Four environments' control periods at once: the smooth substeps in
//! vector arithmetic, every other case on the scalar path.
//!
//! Most substeps of a batch are the same arithmetic in every env: a sliding
//! or held cart between the rail's ends, the motor switch unchanged, one
//! RK4 step; or, where a sliding cart stops inside the substep, the step
//! cut at the stop and the rest of it held or sliding on (two more).
//! Four envs run that step in one set of 256-bit AVX instructions
//! ([`crate::simd4`]) where the CPU has AVX2, detected at run time; without
//! it (or off x86-64) the four envs take the scalar path one by one. The
//! vector code performs the scalar code's operations in the same order,
//! with no fused multiply-add and no reassociation, so every lane's result
//! is bit for bit what [`crate::sim::step_env`] gives a lone env: the
//! tests compare them exactly.
//!
//! A lane whose substep is not smooth (the cart breaking away while held,
//! or stopping twice, inside it; at or reaching a rail end; crossing the
//! soft-limit switch) is redone
//! from the substep's start by the scalar [`crate::sim::drive_substep`], with the
//! thread's remembered sine and cosine set to the lane's own. A model this
//! path does not cover ([`covers`]: no pendulum, the reference arithmetic)
//! runs the scalar period. The terms with a library function in them (the
//! pivot's dry torque, the Stribeck curve) are taken lane by lane with the
//! scalar code's own calls.
//!
//! The arithmetic of [`accelerations`] and [`rk4`] mirrors
//! [`crate::dynamics::Body::accelerations_sc`] and [`crate::dynamics::rk4`]
//! line for line; a change to one must be made to the other, and the
//! bit-for-bit tests (`env-core/tests/lanes.rs`) fail until it is.

#[cfg(target_arch = "x86_64")]
use crate::actuator::Lag;
use crate::dynamics::{reference_path, set_sin_cos_memory, sin_cos_memory, State};
use crate::model::Model;
use crate::scenario::Scenario;
use crate::sensors::Observation;
use crate::sim::{step_env, EnvSlot};

/// Envs per group.
pub const LANES: usize = 4;

/// A thread's remembered `(angle, sin, cos)`, kept per lane (see
/// [`crate::dynamics::sin_cos_memo`]); `NAN` angle: nothing remembered.
pub type Memory = (f64, f64, f64);

/// Whether a model's periods can run on this path: the effects whose
/// arithmetic it does not carry are off, and the thread is not on the
/// reference path. Each condition is the scalar code's own branch.
pub fn covers(m: &Model) -> bool {
    m.body.pivot_inertia_kg_m2 > 0.0
        && m.substeps >= 1
        && !reference_path()
}

/// Advances four envs by one control period each, as [`crate::sim::step_env`]
/// does one; every lane's model must pass [`covers`] (lanes whose
/// period or substep count differ run one by one, as do all four on a CPU
/// without AVX2). Returns each env's reading; the remembered sine and
/// cosine each leaves is its `EnvSlot::trig_memory`, which whatever runs
/// that env's trigonometry next on a thread (its next period, its
/// observer in the task layer) sets there first.
pub fn step_four(
    slots: [&mut EnvSlot; LANES],
    states: [&mut State; LANES],
    commands: [f64; LANES],
    scenario: &Scenario,
) -> [Observation; LANES] {
    let (period_s, count) = (slots[0].model.period_s, slots[0].model.substeps);
    let in_step = slots.iter().all(|s| s.model.period_s == period_s && s.model.substeps == count);
    #[cfg(target_arch = "x86_64")]
    if in_step && std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { vector::step_four_avx2(slots, states, commands, scenario) };
    }
    let _ = in_step;
    let mut readings = [[0.0; 4]; LANES];
    for (l, (slot, state)) in slots.into_iter().zip(states).enumerate() {
        readings[l] = step_env(slot, state, commands[l], scenario);
    }
    readings
}

/// One lane's substep on the scalar path, kept out of line: the fallback
/// is the rare case, and inlined into the vector step it only made that
/// step's code longer (more instructions under callgrind).
#[cfg(target_arch = "x86_64")]
#[inline(never)]
fn fallback_substep(m: &Model, s: State, amp: f64, target: f64, h: (f64, &Lag), enabled: bool) -> State {
    crate::sim::drive_substep(m, s, amp, target, h, enabled)
}

/// The pivot's dry torque of each lane at `theta_dot` (`Body::pivot_friction_n_m`'s
/// dry part), out of line so that the vector step stays as lean without it.
#[cfg(target_arch = "x86_64")]
#[inline(never)]
fn pivot_dry_by_lane(models: &[&Model; LANES], theta_dot: [f64; LANES]) -> [f64; LANES] {
    std::array::from_fn(|l| {
        let b = &models[l].body;
        if b.has_dry_pivot() {
            b.pivot_coulomb_n_m * (theta_dot[l] / b.pivot_coulomb_speed_rad_s).tanh()
        } else {
            0.0
        }
    })
}

/// The rail's dry friction level of each lane sliding at `x_dot` (`RailFriction::dry_n`), out of line.
#[cfg(target_arch = "x86_64")]
#[inline(never)]
fn rail_dry_by_lane(models: &[&Model; LANES], x_dot: [f64; LANES]) -> [f64; LANES] {
    std::array::from_fn(|l| models[l].friction.dry_n(x_dot[l].abs()))
}

#[cfg(target_arch = "x86_64")]
mod vector {
    //! The vector substep. [`accelerations`] and [`rk4`] mirror
    //! `Body::accelerations_sc` and `dynamics::rk4` line for line.

    use super::*;
    use crate::dynamics::{C10, C4, C6, C8, LONG_SERIES_RAD, S3, S5, S7, S9, SHORT_SERIES_RAD};
    use crate::sim::{begin_period, end_period};
    use crate::simd4::{F4, M4};

    /// The four lanes' coefficients of one substep, gathered once per period.
    struct Coefficients<'m, const FULL: bool> {
        gain: F4,
        motor_damping: F4,
        coulomb: F4,
        viscous: F4,
        ml: F4,
        mgl: F4,
        mass_x: F4,
        pivot_inertia: F4,
        pivot_damping: F4,
        inv_pivot_inertia: F4,
        breakaway: F4,
        /// The lanes' models, for the terms with a library function in
        /// them, taken lane by lane with the scalar code's own calls where
        /// any lane has them: the pivot's dry torque (`tanh`) and the
        /// rail's Stribeck curve (`exp`).
        models: [&'m Model; LANES],
        any_pivot_coulomb: bool,
        any_stribeck: bool,
    }

    impl<'m, const FULL: bool> Coefficients<'m, FULL> {
        #[inline(always)]
        fn gather(m: [&'m Model; LANES]) -> Self {
            // (closures build arrays only: a closure is compiled without AVX, so intrinsics stay outside)
            let a = |f: fn(&Model) -> f64| [f(m[0]), f(m[1]), f(m[2]), f(m[3])];
            let g = |f| F4::from_array(a(f));
            Coefficients {
                gain: g(|m| m.drive.gain_n_per_unit),
                motor_damping: g(|m| m.drive.damping_n_s_per_m),
                // `dry_n` where no lane has Stribeck (see `rail_dry`)
                coulomb: g(|m| m.friction.coulomb_n),
                viscous: g(|m| m.friction.viscous_n_s_per_m),
                ml: g(|m| m.body.ml_kg_m),
                mgl: g(|m| m.body.mgl_n_m),
                mass_x: g(|m| m.body.mass_x_kg),
                pivot_inertia: g(|m| m.body.pivot_inertia_kg_m2),
                pivot_damping: g(|m| m.body.pivot_damping_n_m_s),
                inv_pivot_inertia: g(|m| m.body.inv_pivot_inertia_per_kg_m2),
                breakaway: g(|m| m.friction.breakaway_n),
                models: m,
                any_pivot_coulomb: m.iter().any(|m| m.body.has_dry_pivot()),
                any_stribeck: m.iter().any(|m| m.friction.has_stribeck()),
            }
        }
    }

    /// The four lanes' rigid-body states.
    #[derive(Clone, Copy)]
    struct States {
        x: F4,
        xd: F4,
        th: F4,
        thd: F4,
    }

    impl States {
        #[inline(always)]
        fn lanes(&self) -> [State; LANES] {
            let (x, xd, th, thd) = (self.x.to_array(), self.xd.to_array(), self.th.to_array(), self.thd.to_array());
            std::array::from_fn(|l| State { x_m: x[l], x_dot_m_s: xd[l], theta_rad: th[l], theta_dot_rad_s: thd[l] })
        }

        #[inline(always)]
        fn from_lanes(s: &[State; LANES]) -> States {
            let a = |f: fn(&State) -> f64| [f(&s[0]), f(&s[1]), f(&s[2]), f(&s[3])];
            States {
                x: F4::from_array(a(|s| s.x_m)),
                xd: F4::from_array(a(|s| s.x_dot_m_s)),
                th: F4::from_array(a(|s| s.theta_rad)),
                thd: F4::from_array(a(|s| s.theta_dot_rad_s)),
            }
        }

        /// `if flag { a } else { b }` in each lane.
        #[inline(always)]
        fn select(m: M4, a: &States, b: &States) -> States {
            States { x: m.select(a.x, b.x), xd: m.select(a.xd, b.xd), th: m.select(a.th, b.th), thd: m.select(a.thd, b.thd) }
        }
    }

    /// How a lane's cart moves over a substep: sliding (in direction
    /// `sign`, 0 without dry friction) or held by static friction (`stuck`).
    struct Motion {
        u: F4,
        sign: F4,
        stuck: M4,
    }

    /// Each lane's remembered angle, sine and cosine.
    #[derive(Clone, Copy)]
    struct Memories {
        th: F4,
        s: F4,
        c: F4,
    }

    impl Memories {
        /// `if flag { a } else { b }` in each lane.
        #[inline(always)]
        fn select(m: M4, a: &Memories, b: &Memories) -> Memories {
            Memories { th: m.select(a.th, b.th), s: m.select(a.s, b.s), c: m.select(a.c, b.c) }
        }

        /// `crate::dynamics::sin_cos_memo` in each lane: the remembered
        /// values where the angle matches, else the library's (remembered).
        #[inline(always)]
        fn recall(&mut self, theta: F4) -> (F4, F4) {
            let hit = self.th.eq(theta);
            if hit.bits() != 0b1111 {
                let (t, mut s, mut c) = (theta.to_array(), self.s.to_array(), self.c.to_array());
                let bits = hit.bits();
                for l in (0..LANES).filter(|&l| bits & (1 << l) == 0) {
                    (s[l], c[l]) = t[l].sin_cos();
                }
                *self = Memories { th: theta, s: F4::from_array(s), c: F4::from_array(c) };
            }
            (self.s, self.c)
        }
    }

    /// `(x'', theta'')` of each lane: while sliding, the motor's force and
    /// the rail's friction (`Model::slide_or_stick`'s closure) through
    /// `Body::accelerations_sc`; while stuck, the pendulum on a fixed cart
    /// (`Model::stuck_substep`).
    #[inline(always)]
    fn accelerations<const FULL: bool>(c: &Coefficients<'_, FULL>, m: &Motion, z: &States, sn: F4, cs: F4) -> (F4, F4) {
        let force = (c.gain * m.u - c.motor_damping * z.xd) + (-m.sign * rail_dry(c, z.xd) - c.viscous * z.xd);
        let r_x = force + c.ml * z.thd * z.thd * sn;
        let r_t = pivot_torque(c, sn, z.thd);
        let a12 = c.ml * cs;
        let det = c.mass_x * c.pivot_inertia - a12 * a12;
        let num_x = r_x * c.pivot_inertia - a12 * r_t;
        let num_t = c.mass_x * r_t - a12 * r_x;
        let inv_det = 1.0 / det;
        let fixed = r_t * c.inv_pivot_inertia;
        (m.stuck.select(F4::splat(0.0), num_x * inv_det), m.stuck.select(fixed, num_t * inv_det))
    }

    /// Gravity's torque less the pivot's friction, N m (`Body::pivot_friction_n_m`).
    #[inline(always)]
    fn pivot_torque<const FULL: bool>(c: &Coefficients<'_, FULL>, sn: F4, thd: F4) -> F4 {
        c.mgl * sn - (c.pivot_damping * thd + pivot_dry(c, thd))
    }

    /// The pivot's dry torque in each lane, 0 where it is off (the scalar
    /// code adds its 0.0 too).
    #[inline(always)]
    fn pivot_dry<const FULL: bool>(c: &Coefficients<'_, FULL>, thd: F4) -> F4 {
        if !FULL || !c.any_pivot_coulomb {
            return F4::splat(0.0);
        }
        F4::from_array(pivot_dry_by_lane(&c.models, thd.to_array()))
    }

    /// The rail's dry friction level while sliding at `xd` in each lane
    /// (`RailFriction::dry_n`): Coulomb's, or the Stribeck curve's.
    #[inline(always)]
    fn rail_dry<const FULL: bool>(c: &Coefficients<'_, FULL>, xd: F4) -> F4 {
        if !FULL || !c.any_stribeck {
            return c.coulomb;
        }
        F4::from_array(rail_dry_by_lane(&c.models, xd.to_array()))
    }

    /// The rail friction that holds each lane's cart at rest under motor
    /// force `drive` (`Body::holding_friction_n`).
    #[inline(always)]
    fn holding<const FULL: bool>(c: &Coefficients<'_, FULL>, sn: F4, cs: F4, thd: F4, drive: F4) -> F4 {
        let thdd = pivot_torque(c, sn, thd) * c.inv_pivot_inertia;
        -(drive + c.ml * thd * thd * sn - c.ml * cs * thdd)
    }

    /// `dynamics::sin_cos_near` in each lane: the short series, the long
    /// ones only where a lane needs them, the library's values for a lane
    /// whose step is beyond both.
    #[inline(always)]
    fn sin_cos_near(s0: F4, c0: F4, d: F4, theta: F4) -> (F4, F4) {
        // `short_series` and `long_series` of `crate::dynamics`, lane-wise
        let d2 = d * d;
        let mut sd = d - d * d2 * (S3 - d2 * S5);
        let mut cd = 1.0 - d2 * (0.5 - d2 * (C4 - d2 * C6));
        let short = d.abs().lt(F4::splat(SHORT_SERIES_RAD));
        if short.bits() != 0b1111 {
            let long = d - d * d2 * (S3 - d2 * (S5 - d2 * (S7 - d2 * S9)));
            let long_c = 1.0 - d2 * (0.5 - d2 * (C4 - d2 * (C6 - d2 * (C8 - d2 * C10))));
            sd = short.select(sd, long);
            cd = short.select(cd, long_c);
        }
        let (s, c) = (s0 * cd + c0 * sd, c0 * cd - s0 * sd);
        let far = F4::splat(LONG_SERIES_RAD).lt(d.abs());
        if !far.any() {
            return (s, c);
        }
        let (t, mut s, mut c) = (theta.to_array(), s.to_array(), c.to_array());
        let bits = far.bits();
        for l in (0..LANES).filter(|&l| bits & (1 << l) != 0) {
            (s[l], c[l]) = t[l].sin_cos();
        }
        (F4::from_array(s), F4::from_array(c))
    }

    /// One RK4 step of each lane over its `h` (`dynamics::rk4`), from the
    /// start's sine and cosine; returns the end states and the end angles'
    /// sine and cosine, rotated from the start's.
    #[inline(always)]
    fn rk4<const FULL: bool>(c: &Coefficients<'_, FULL>, m: &Motion, s: &States, s0: F4, c0: F4, h: F4) -> (States, F4, F4) {
        let k1 = deriv(c, m, s, s0, c0);
        let k2 = stage(c, m, s, s0, c0, &advance(s, &k1, 0.5 * h));
        let k3 = stage(c, m, s, s0, c0, &advance(s, &k2, 0.5 * h));
        let k4 = stage(c, m, s, s0, c0, &advance(s, &k3, h));
        // (a function, not `array::from_fn`: its closure is compiled without AVX)
        let k = [rk4_mean(&k1, &k2, &k3, &k4, 0), rk4_mean(&k1, &k2, &k3, &k4, 1), rk4_mean(&k1, &k2, &k3, &k4, 2), rk4_mean(&k1, &k2, &k3, &k4, 3)];
        let end = advance(s, &k, h);
        let (se, ce) = sin_cos_near(s0, c0, end.th - s.th, end.th);
        (end, se, ce)
    }

    /// A substep whose sliding cart reached a velocity zero inside it, for
    /// each lane, as the scalar substep takes it (`Model::slide_or_stick`'s
    /// cut, then `Model::substep_on_rail`'s second pass): the step redone to
    /// the zero, the cart at rest there, and the time left either held by
    /// friction or sliding the way the net force breaks it away. `first` is
    /// the first pass's end; `cut` the lanes that stopped.
    ///
    /// Returns the end, the memory it leaves, and where that is the scalar
    /// substep's own result: not where the second pass would cut again (a
    /// breakaway while held, another zero), which the caller leaves to the
    /// scalar path. Under random commands one lane-substep in 18 stops
    /// inside; redone on the scalar path, those took 19 % of a batch step.
    #[inline(always)]
    fn cut_at_rest<const FULL: bool>(
        c: &Coefficients<'_, FULL>,
        m: &Motion,
        z: &States,
        (first, se, ce): (&States, F4, F4),
        (h, cut): (f64, M4),
        drive: F4,
    ) -> (States, Memories, M4) {
        let zero = F4::splat(0.0);
        let h = F4::splat(h);
        // The thread remembers the first pass's end angle; the redo from
        // the start looks its own up: the library's values, unless the
        // angle did not move. (Only for the lanes that cut: the others'
        // results are not used, and the library call is what costs.)
        let mut memory = Memories { th: cut.select(first.th, z.th), s: se, c: ce };
        let v0 = z.xd;
        let tau = v0.eq(zero).select(h, h * v0 / (v0 - first.xd));
        let (s0, c0) = memory.recall(z.th);
        let (mut rest, s1, c1) = rk4(c, m, z, s0, c0, tau);
        rest.xd = zero;
        let left = h - tau;
        // (the scalar loop's end: no second pass over what is left of `h`)
        let done = left.le(F4::splat(1e-9) * h);
        let hold = holding(c, s1, c1, rest.thd, drive);
        let held = hold.abs().le(c.breakaway);
        let second = Motion { u: m.u, sign: -hold.signum(), stuck: held };
        let (next, s2, c2) = rk4(c, &second, &rest, s1, c1, left);
        let moved = States { x: held.select(rest.x, next.x), xd: held.select(zero, next.xd), th: next.th, thd: next.thd };
        // held to the end (`Model::stay_stuck`), or sliding on without another zero
        let (g0, g1) = (hold.abs() - c.breakaway, holding(c, s2, c2, next.thd, drive).abs() - c.breakaway);
        let stays = g1.le(zero).or(zero.le(g0));
        let slides = (next.xd * second.sign).lt(zero).not();
        let fits = done.or(hold.eq(hold).and(held.and(stays).or(held.not().and(slides))));
        let rested = Memories { th: rest.th, s: s1, c: c1 };
        let end = States::select(done, &rest, &moved);
        (end, Memories::select(done, &rested, &Memories { th: next.th, s: s2, c: c2 }), fits)
    }

    /// Component `i` of RK4's weighted mean of the stage derivatives.
    #[inline(always)]
    fn rk4_mean(k1: &[F4; 4], k2: &[F4; 4], k3: &[F4; 4], k4: &[F4; 4], i: usize) -> F4 {
        (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) * (1.0 / 6.0)
    }

    /// The state derivative `[x', x'', theta', theta'']` of each lane at `z`.
    #[inline(always)]
    fn deriv<const FULL: bool>(c: &Coefficients<'_, FULL>, m: &Motion, z: &States, sn: F4, cs: F4) -> [F4; 4] {
        let (xdd, thdd) = accelerations(c, m, z, sn, cs);
        [z.xd, xdd, z.thd, thdd]
    }

    /// A stage's derivative at `z`, its trigonometry rotated from the step's start `s`.
    #[inline(always)]
    fn stage<const FULL: bool>(c: &Coefficients<'_, FULL>, m: &Motion, s: &States, s0: F4, c0: F4, z: &States) -> [F4; 4] {
        let (sn, cs) = sin_cos_near(s0, c0, z.th - s.th, z.th);
        deriv(c, m, z, sn, cs)
    }

    /// `s + a k`.
    #[inline(always)]
    fn advance(s: &States, k: &[F4; 4], a: F4) -> States {
        States { x: s.x + a * k[0], xd: s.xd + a * k[1], th: s.th + a * k[2], thd: s.thd + a * k[3] }
    }

    /// Where a substep's end lies for the scalar substep's last checks.
    struct Bounds {
        rail: F4,
        soft: F4,
        /// Whether each lane has a soft-limit switch.
        soft_switch: M4,
        /// Whether the switch let the motor run at the substep's start.
        enabled: M4,
    }

    impl Bounds {
        /// Whether the end `e` is the substep's end: inside the rail's
        /// ends (`Model::substep`), the motor switch as at the start
        /// (`sim::drive_substep`).
        #[inline(always)]
        fn inside(&self, e: &States) -> M4 {
            e.x.abs().le(self.rail).and(same(e.x.abs().lt(self.soft), self.enabled).or(self.soft_switch.not()))
        }
    }

    /// `a == b` of two flag sets.
    #[inline(always)]
    fn same(a: M4, b: M4) -> M4 {
        a.and(b).or(a.not().and(b.not()))
    }

    #[target_feature(enable = "avx2")]
    pub(super) fn step_four_avx2(
        slots: [&mut EnvSlot; LANES],
        states: [&mut State; LANES],
        commands: [f64; LANES],
        scenario: &Scenario,
    ) -> [Observation; LANES] {
        let mut targets = [0.0; LANES];
        for l in 0..LANES {
            targets[l] = begin_period(slots[l], states[l], commands[l], scenario);
        }
        let models = [&slots[0].model, &slots[1].model, &slots[2].model, &slots[3].model];
        let start = [*states[0], *states[1], *states[2], *states[3]];
        let amps = [slots[0].amp_state, slots[1].amp_state, slots[2].amp_state, slots[3].amp_state];
        let trig = [slots[0].trig_memory, slots[1].trig_memory, slots[2].trig_memory, slots[3].trig_memory];
        // the effects with per-lane terms compiled in only where a lane has one
        let full = models.iter().any(|m| m.amp.time_constant_s > 0.0 || m.friction.has_stribeck() || m.body.has_dry_pivot());
        let z = States::from_lanes(&start);
        let (end, memory, amps) = if full { substeps::<true>(models, z, trig, targets, amps) } else { substeps::<false>(models, z, trig, targets, amps) };
        let end = end.lanes();
        let mut readings = [[0.0; 4]; LANES];
        for l in 0..LANES {
            slots[l].trig_memory = memory[l];
            readings[l] = end_period(slots[l], states[l], end[l], amps[l]);
        }
        readings
    }

    /// The period's substeps of four lanes from `z` and amplifier outputs
    /// `amps`, starting from each env's memory (`EnvSlot::trig_memory`);
    /// returns the end states, each lane's memory and the amplifier outputs
    /// at the end.
    #[inline(always)]
    fn substeps<const FULL: bool>(
        models: [&Model; LANES],
        mut z: States,
        trig: [Memory; LANES],
        targets: [f64; LANES],
        amps: [f64; LANES],
    ) -> (States, [Memory; LANES], [f64; LANES]) {
        let c = Coefficients::<FULL>::gather(models);
        let a = |f: fn(&Model) -> f64| [f(models[0]), f(models[1]), f(models[2]), f(models[3])];
        let (rail, soft) = (F4::from_array(a(|m| m.rail_half_length_m)), F4::from_array(a(|m| m.soft_limit_m)));
        let soft_switch = M4::from_bools(models.map(|m| m.soft_limit_m.is_finite()));
        let dry = F4::splat(0.0).lt(c.breakaway);
        let target = F4::from_array(targets);
        let h = models[0].substep_s();
        // the amplifier's lag over a substep, as `step_env` takes it once a period
        let lags = if FULL { models.map(|m| m.amp.lag_over(h)) } else { [Lag::NONE; LANES] };
        let lagged = M4::from_bools(lags.map(|g| g.on));
        let (mean_factor, end_factor) = (F4::from_array(lags.map(|g| g.mean_factor)), F4::from_array(lags.map(|g| g.end_factor)));
        let mut amp = F4::from_array(amps);
        let mut memory = Memories { th: F4::from_array(trig.map(|m| m.0)), s: F4::from_array(trig.map(|m| m.1)), c: F4::from_array(trig.map(|m| m.2)) };
        for _ in 0..models[0].substeps {
            let enabled = z.x.abs().lt(soft);
            let mean = if FULL { lagged.select(target + (amp - target) * mean_factor, target) } else { target };
            let u = enabled.select(mean, F4::splat(0.0));
            let (s0, c0) = memory.recall(z.th);
            // A cart at rest on dry friction stays stuck while friction
            // holds it (the stick test of `Model::slide_or_stick`).
            let at_rest = dry.and(z.xd.eq(F4::splat(0.0)));
            let drive = c.gain * u - c.motor_damping * 0.0;
            let hold0 = if at_rest.any() { holding(&c, s0, c0, z.thd, drive) } else { F4::splat(0.0) };
            let stuck = at_rest.and(hold0.abs().le(c.breakaway));
            // Smooth from the start: between the ends, and numbers.
            let candidate = z.x.abs().lt(rail).and(z.xd.eq(z.xd)).and(hold0.eq(hold0));
            // `f64::signum` where there is dry friction, else 0; a cart
            // breaking away from rest slides along the net force
            // (`RailFriction::breaks_away`)
            let sign = at_rest.and(stuck.not()).select(-hold0.signum(), dry.select(z.xd.signum(), F4::splat(0.0)));
            let motion = Motion { u, sign, stuck };
            let (next, se, ce) = rk4(&c, &motion, &z, s0, c0, F4::splat(h));
            let held = if stuck.any() {
                // still held at the end (else breakaway is located inside the substep)
                let hold1 = holding(&c, se, ce, next.thd, drive);
                let (g0, g1) = (hold0.abs() - c.breakaway, hold1.abs() - c.breakaway);
                g1.le(F4::splat(0.0)).or(F4::splat(0.0).le(g0))
            } else {
                M4::none()
            };
            // (a function, not a closure: a closure is compiled without AVX)
            let bounds = Bounds { rail, soft, soft_switch, enabled };
            let crossed = dry.and((next.xd * sign).lt(F4::splat(0.0)));
            let smooth = candidate.and(stuck.and(held).or(stuck.not().and(crossed.not()).and(bounds.inside(&next))));
            let moved = States { x: stuck.select(z.x, next.x), xd: stuck.select(F4::splat(0.0), next.xd), th: next.th, thd: next.thd };
            let before = (z, memory);
            let mut after = (States::select(smooth, &moved, &z), Memories::select(smooth, &Memories { th: next.th, s: se, c: ce }, &memory));
            let cut = candidate.and(stuck.not()).and(crossed);
            let smooth = if cut.any() {
                let (end, end_memory, fits) = cut_at_rest(&c, &motion, &z, (&next, se, ce), (h, cut), drive);
                let cut_smooth = cut.and(fits).and(bounds.inside(&end));
                after = (States::select(cut_smooth, &end, &after.0), Memories::select(cut_smooth, &end_memory, &after.1));
                smooth.or(cut_smooth)
            } else {
                smooth
            };
            (z, memory) = after;
            if smooth.bits() != 0b1111 {
                (z, memory) = scalar_lanes(models, smooth, before, (z, memory), (&amp.to_array(), &targets), (h, &lags), enabled);
            }
            amp = if FULL { lagged.select(target + (amp - target) * end_factor, target) } else { target };
        }
        let (th, s, c) = (memory.th.to_array(), memory.s.to_array(), memory.c.to_array());
        (z, [0, 1, 2, 3].map(|l| (th[l], s[l], c[l])), amp.to_array())
    }

    /// The lanes not `smooth` redone from `before` by the scalar substep,
    /// each with its own remembered sine and cosine; the others as `after`.
    /// Inlined into `substeps` (AVX2 code): out of line, its arguments
    /// passed through memory cost 3 % of a batch step under callgrind.
    #[inline(always)]
    fn scalar_lanes(
        models: [&Model; LANES],
        smooth: M4,
        before: (States, Memories),
        after: (States, Memories),
        (amps, targets): (&[f64; LANES], &[f64; LANES]),
        (h, lags): (f64, &[Lag; LANES]),
        enabled: M4,
    ) -> (States, Memories) {
        let (mut z, start) = (after.0.lanes(), before.0.lanes());
        let (mut th, mut s, mut c) = (after.1.th.to_array(), after.1.s.to_array(), after.1.c.to_array());
        let (th0, s0, c0) = (before.1.th.to_array(), before.1.s.to_array(), before.1.c.to_array());
        let bits = smooth.bits();
        for l in (0..LANES).filter(|&l| bits & (1 << l) == 0) {
            set_sin_cos_memory((th0[l], s0[l], c0[l]));
            z[l] = fallback_substep(models[l], start[l], amps[l], targets[l], (h, &lags[l]), enabled.bits() & (1 << l) != 0);
            (th[l], s[l], c[l]) = sin_cos_memory();
        }
        (States::from_lanes(&z), Memories { th: F4::from_array(th), s: F4::from_array(s), c: F4::from_array(c) })
    }
}
