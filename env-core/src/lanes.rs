//! Four environments' control periods at once: the smooth substeps in
//! vector arithmetic, every other case on the scalar path.
//!
//! Most substeps of a batch are the same arithmetic in every env: a sliding
//! cart between the rail's ends, the motor switch unchanged, one RK4 step.
//! Four envs run that step in one set of vector instructions (256-bit AVX
//! where the CPU has AVX2, detected at run time; two 128-bit halves
//! elsewhere). The vector code performs the scalar code's operations in the
//! same order, with no fused multiply-add and no reassociation, so every
//! lane's result is bit for bit what [`crate::sim::step_env`] gives a lone
//! env: the batch tests compare them exactly.
//!
//! A lane whose substep is not smooth (the cart stuck or reversing inside
//! it, at or reaching a rail end, crossing the soft-limit switch) is redone
//! from the substep's start by the scalar [`drive_substep`], with the
//! thread's remembered sine and cosine set to the lane's own. A model this
//! path does not cover ([`covers`]: amplifier lag, Stribeck friction, the
//! pivot's dry friction, no pendulum, the reference arithmetic) runs the
//! scalar period.
//!
//! The arithmetic of [`accelerations`] and [`rk4`] mirrors
//! [`crate::dynamics::Body::accelerations_sc`] and [`crate::dynamics::rk4`]
//! line for line; a change to one must be made to the other, and the
//! bit-for-bit tests (`env-core/tests/lanes.rs`) fail until it is.

use crate::dynamics::{
    reference_path, set_sin_cos_memory, sin_cos_memory, State, C10, C4, C6, C8, LONG_SERIES_RAD, S3, S5, S7, S9,
    SHORT_SERIES_RAD,
};
use crate::model::Model;
use crate::scenario::Scenario;
use crate::sensors::Observation;
use crate::sim::{begin_period, drive_substep, end_period, step_env, EnvSlot};

/// Envs per group.
pub const LANES: usize = 4;

type F4 = [f64; LANES];

/// A thread's remembered `(angle, sin, cos)`, kept per lane (see
/// [`crate::dynamics::sin_cos_memo`]); `NAN` angle: nothing remembered.
type Memory = (f64, f64, f64);

const FORGOTTEN: Memory = (f64::NAN, 0.0, 0.0);

/// Lane-wise `f(0), ..., f(3)`: written per lane, compiled to vector
/// instructions (the closures inline into straight-line code).
#[inline(always)]
fn v(f: impl Fn(usize) -> f64) -> F4 {
    [f(0), f(1), f(2), f(3)]
}

/// Lane-wise flags, as [`v`].
#[inline(always)]
fn flags(f: impl Fn(usize) -> bool) -> [bool; LANES] {
    [f(0), f(1), f(2), f(3)]
}

/// Whether a model's periods can run on this path: the effects whose
/// arithmetic it does not carry are off, and the thread is not on the
/// reference path. Each condition is the scalar code's own branch.
pub fn covers(m: &Model) -> bool {
    m.amp.time_constant_s <= 0.0
        && m.friction.stribeck_velocity_m_s <= 0.0
        && m.body.pivot_coulomb_n_m <= 0.0
        && m.body.pivot_inertia_kg_m2 > 0.0
        && m.substeps >= 1
        && !reference_path()
}

/// The four lanes' coefficients of one substep, gathered once per period.
struct Coefficients {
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
}

impl Coefficients {
    fn gather(models: [&Model; LANES]) -> Self {
        let g = |f: fn(&Model) -> f64| v(|l| f(models[l]));
        Coefficients {
            gain: g(|m| m.drive.gain_n_per_unit),
            motor_damping: g(|m| m.drive.damping_n_s_per_m),
            // dry_n without Stribeck (`covers`)
            coulomb: g(|m| m.friction.coulomb_n),
            viscous: g(|m| m.friction.viscous_n_s_per_m),
            ml: g(|m| m.body.ml_kg_m),
            mgl: g(|m| m.body.mgl_n_m),
            mass_x: g(|m| m.body.mass_x_kg),
            pivot_inertia: g(|m| m.body.pivot_inertia_kg_m2),
            pivot_damping: g(|m| m.body.pivot_damping_n_m_s),
            inv_pivot_inertia: g(|m| m.body.inv_pivot_inertia_per_kg_m2),
            breakaway: g(|m| m.friction.breakaway_n),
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
    fn lane(&self, l: usize) -> State {
        State { x_m: self.x[l], x_dot_m_s: self.xd[l], theta_rad: self.th[l], theta_dot_rad_s: self.thd[l] }
    }

    fn set_lane(&mut self, l: usize, s: State) {
        (self.x[l], self.xd[l], self.th[l], self.thd[l]) = (s.x_m, s.x_dot_m_s, s.theta_rad, s.theta_dot_rad_s);
    }
}

/// How a lane's cart moves over a substep: sliding (in direction `sign`,
/// 0 without dry friction) or held by static friction (`stuck`).
struct Motion {
    u: F4,
    sign: F4,
    stuck: [bool; LANES],
}

/// `(x'', theta'')` of each lane: while sliding, the motor's force and the
/// rail's friction ([`crate::model::Model::slide_or_stick`]'s closure)
/// through [`crate::dynamics::Body::accelerations_sc`]; while stuck, the
/// pendulum on a fixed cart ([`crate::model::Model::stuck_substep`]).
#[inline(always)]
fn accelerations(c: &Coefficients, m: &Motion, z: &States, sn: &F4, cs: &F4) -> (F4, F4) {
    let force = v(|l| (c.gain[l] * m.u[l] - c.motor_damping[l] * z.xd[l]) + (-m.sign[l] * c.coulomb[l] - c.viscous[l] * z.xd[l]));
    let r_x = v(|l| force[l] + c.ml[l] * z.thd[l] * z.thd[l] * sn[l]);
    let r_t = pivot_torque(c, sn, &z.thd);
    let a12 = v(|l| c.ml[l] * cs[l]);
    let det = v(|l| c.mass_x[l] * c.pivot_inertia[l] - a12[l] * a12[l]);
    let num_x = v(|l| r_x[l] * c.pivot_inertia[l] - a12[l] * r_t[l]);
    let num_t = v(|l| c.mass_x[l] * r_t[l] - a12[l] * r_x[l]);
    let inv_det = v(|l| 1.0 / det[l]);
    let fixed = v(|l| r_t[l] * c.inv_pivot_inertia[l]);
    (
        v(|l| if m.stuck[l] { 0.0 } else { num_x[l] * inv_det[l] }),
        v(|l| if m.stuck[l] { fixed[l] } else { num_t[l] * inv_det[l] }),
    )
}

/// Gravity's torque less the pivot's viscous friction, N m (the pivot's
/// dry torque is 0 here, see [`covers`]: the scalar code adds its 0.0 too).
#[inline(always)]
fn pivot_torque(c: &Coefficients, sn: &F4, thd: &F4) -> F4 {
    v(|l| c.mgl[l] * sn[l] - (c.pivot_damping[l] * thd[l] + 0.0))
}

/// The rail friction that holds each lane's cart at rest under motor
/// force `drive` ([`crate::dynamics::Body::holding_friction_n`]).
#[inline(always)]
fn holding(c: &Coefficients, sn: &F4, cs: &F4, thd: &F4, drive: &F4) -> F4 {
    let torque = pivot_torque(c, sn, thd);
    let thdd = v(|l| torque[l] * c.inv_pivot_inertia[l]);
    v(|l| -(drive[l] + c.ml[l] * thd[l] * thd[l] * sn[l] - c.ml[l] * cs[l] * thdd[l]))
}

/// [`crate::dynamics::sin_cos_near`] in each lane: both series, each lane
/// taking the one the scalar code takes, and the library's values for a
/// lane whose step is beyond the series.
#[inline(always)]
fn sin_cos_near(s0: &F4, c0: &F4, d: &F4, theta: &F4) -> (F4, F4) {
    // `short_series` and `long_series` of `crate::dynamics`, lane-wise; the
    // long ones only when a lane needs them (a fast swing)
    let d2 = v(|l| d[l] * d[l]);
    let mut sd = v(|l| d[l] - d[l] * d2[l] * (S3 - d2[l] * S5));
    let mut cd = v(|l| 1.0 - d2[l] * (0.5 - d2[l] * (C4 - d2[l] * C6)));
    if !d.iter().all(|d| d.abs() < SHORT_SERIES_RAD) {
        let long = v(|l| d[l] - d[l] * d2[l] * (S3 - d2[l] * (S5 - d2[l] * (S7 - d2[l] * S9))));
        let long_c = v(|l| 1.0 - d2[l] * (0.5 - d2[l] * (C4 - d2[l] * (C6 - d2[l] * (C8 - d2[l] * C10)))));
        sd = v(|l| if d[l].abs() < SHORT_SERIES_RAD { sd[l] } else { long[l] });
        cd = v(|l| if d[l].abs() < SHORT_SERIES_RAD { cd[l] } else { long_c[l] });
    }
    let mut s = v(|l| s0[l] * cd[l] + c0[l] * sd[l]);
    let mut c = v(|l| c0[l] * cd[l] - s0[l] * sd[l]);
    for l in 0..LANES {
        if d[l].abs() > LONG_SERIES_RAD {
            (s[l], c[l]) = theta[l].sin_cos();
        }
    }
    (s, c)
}

/// One RK4 step of each lane over `h` ([`crate::dynamics::rk4`]), from the
/// start's sine and cosine `(s0, c0)`; returns the end states and the end
/// angles' sine and cosine, rotated from the start's. (Helpers, not
/// closures: a closure is compiled without the caller's AVX2.)
#[inline(always)]
fn rk4(c: &Coefficients, m: &Motion, s: &States, s0: &F4, c0: &F4, h: f64) -> (States, F4, F4) {
    let k1 = deriv(c, m, s, s0, c0);
    let k2 = stage(c, m, s, s0, c0, &advance(s, &k1, 0.5 * h));
    let k3 = stage(c, m, s, s0, c0, &advance(s, &k2, 0.5 * h));
    let k4 = stage(c, m, s, s0, c0, &advance(s, &k3, h));
    let mut k = [[0.0; LANES]; 4];
    for i in 0..4 {
        k[i] = v(|l| (k1[i][l] + 2.0 * k2[i][l] + 2.0 * k3[i][l] + k4[i][l]) * (1.0 / 6.0));
    }
    let end = advance(s, &k, h);
    let (se, ce) = sin_cos_near(s0, c0, &v(|l| end.th[l] - s.th[l]), &end.th);
    (end, se, ce)
}

/// The state derivative `[x', x'', theta', theta'']` of each lane at `z`.
#[inline(always)]
fn deriv(c: &Coefficients, m: &Motion, z: &States, sn: &F4, cs: &F4) -> [F4; 4] {
    let (xdd, thdd) = accelerations(c, m, z, sn, cs);
    [z.xd, xdd, z.thd, thdd]
}

/// A stage's derivative at `z`, its trigonometry rotated from the step's start `s`.
#[inline(always)]
fn stage(c: &Coefficients, m: &Motion, s: &States, s0: &F4, c0: &F4, z: &States) -> [F4; 4] {
    let (sn, cs) = sin_cos_near(s0, c0, &v(|l| z.th[l] - s.th[l]), &z.th);
    deriv(c, m, z, &sn, &cs)
}

/// `s + a k`, lane-wise.
#[inline(always)]
fn advance(s: &States, k: &[F4; 4], a: f64) -> States {
    States {
        x: v(|l| s.x[l] + a * k[0][l]),
        xd: v(|l| s.xd[l] + a * k[1][l]),
        th: v(|l| s.th[l] + a * k[2][l]),
        thd: v(|l| s.thd[l] + a * k[3][l]),
    }
}

/// Advances four envs by one control period each, as [`crate::sim::step_env`]
/// does one; every lane's model must pass [`covers`] (lanes whose
/// period or substep count differ run one by one). Returns each env's
/// reading and the remembered sine and cosine it leaves, which the caller
/// sets before anything else of that env runs on the thread (its observer).
pub fn step_four(
    slots: [&mut EnvSlot; LANES],
    states: [&mut State; LANES],
    commands: F4,
    scenario: &Scenario,
) -> ([Observation; LANES], [Memory; LANES]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, checked just above.
        return unsafe { step_four_avx2(slots, states, commands, scenario) };
    }
    step_four_any(slots, states, commands, scenario)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn step_four_avx2(
    slots: [&mut EnvSlot; LANES],
    states: [&mut State; LANES],
    commands: F4,
    scenario: &Scenario,
) -> ([Observation; LANES], [Memory; LANES]) {
    step_four_any(slots, states, commands, scenario)
}

/// [`step_four`] compiled for whatever the caller's target is.
#[inline(always)]
fn step_four_any(
    slots: [&mut EnvSlot; LANES],
    states: [&mut State; LANES],
    commands: F4,
    scenario: &Scenario,
) -> ([Observation; LANES], [Memory; LANES]) {
    let (period_s, count) = (slots[0].model.period_s, slots[0].model.substeps);
    if slots.iter().any(|s| s.model.period_s != period_s || s.model.substeps != count) {
        // lanes in step need one substep length (never the case without a randomized period)
        let mut readings = [[0.0; 4]; LANES];
        let mut memory = [FORGOTTEN; LANES];
        for (l, (slot, state)) in slots.into_iter().zip(states).enumerate() {
            readings[l] = step_env(slot, state, commands[l], scenario);
            memory[l] = sin_cos_memory();
        }
        return (readings, memory);
    }
    let mut targets = [0.0; LANES];
    for l in 0..LANES {
        targets[l] = begin_period(slots[l], states[l], commands[l], scenario);
    }
    let models = [&slots[0].model, &slots[1].model, &slots[2].model, &slots[3].model];
    let mut z = States {
        x: v(|l| states[l].x_m),
        xd: v(|l| states[l].x_dot_m_s),
        th: v(|l| states[l].theta_rad),
        thd: v(|l| states[l].theta_dot_rad_s),
    };
    let memory = substeps(models, &mut z, &targets);
    let mut readings = [[0.0; 4]; LANES];
    for l in 0..LANES {
        // without amplifier lag (`covers`) the output is the target once a substep ran
        readings[l] = end_period(slots[l], states[l], z.lane(l), targets[l]);
    }
    (readings, memory)
}

/// The period's substeps of four lanes, from a forgotten memory (each
/// period starts from the library's sine and cosine); returns each lane's
/// memory at the end.
#[inline(always)]
fn substeps(models: [&Model; LANES], z: &mut States, targets: &F4) -> [Memory; LANES] {
    let c = Coefficients::gather(models);
    let h = models[0].substep_s();
    let dry = flags(|l| models[l].friction.has_dry());
    let mut memory = [FORGOTTEN; LANES];
    for _ in 0..models[0].substeps {
        let enabled = flags(|l| models[l].motor_enabled(z.x[l]));
        let u = v(|l| if enabled[l] { targets[l] } else { 0.0 });
        let mut s0 = [0.0; LANES];
        let mut c0 = [0.0; LANES];
        for l in 0..LANES {
            (s0[l], c0[l]) = recall(&mut memory[l], z.th[l]);
        }
        // A cart at rest on dry friction stays stuck while friction holds it
        // (the stick test of `Model::slide_or_stick`).
        let at_rest = flags(|l| dry[l] && z.xd[l] == 0.0);
        let drive = v(|l| c.gain[l] * u[l] - c.motor_damping[l] * 0.0);
        let hold0 = if at_rest.contains(&true) { holding(&c, &s0, &c0, &z.thd, &drive) } else { [0.0; LANES] };
        let stuck = flags(|l| at_rest[l] && hold0[l].abs() <= c.breakaway[l]);
        // Smooth from the start: between the ends, and sliding or held.
        let candidate = flags(|l| z.x[l].abs() < models[l].rail_half_length_m && (!at_rest[l] || stuck[l]));
        let motion = Motion { u, sign: v(|l| if dry[l] { z.xd[l].signum() } else { 0.0 }), stuck };
        let (next, se, ce) = rk4(&c, &motion, z, &s0, &c0, h);
        let hold1 = if stuck.contains(&true) { holding(&c, &se, &ce, &next.thd, &drive) } else { [0.0; LANES] };
        for l in 0..LANES {
            let m = &models[l];
            let smooth = candidate[l]
                && if stuck[l] {
                    // still held at the end (else breakaway is located inside the substep)
                    let (g0, g1) = (hold0[l].abs() - c.breakaway[l], hold1[l].abs() - c.breakaway[l]);
                    g1 <= 0.0 || g0 >= 0.0
                } else {
                    !(dry[l] && next.xd[l] * motion.sign[l] < 0.0)
                        && next.x[l].abs() <= m.rail_half_length_m
                        && (m.motor_enabled(next.x[l]) == enabled[l] || !m.soft_limit_m.is_finite())
                };
            if smooth {
                let (x, xd) = if stuck[l] { (z.x[l], 0.0) } else { (next.x[l], next.xd[l]) };
                z.set_lane(l, State { x_m: x, x_dot_m_s: xd, theta_rad: next.th[l], theta_dot_rad_s: next.thd[l] });
                memory[l] = (next.th[l], se[l], ce[l]);
            } else {
                set_sin_cos_memory(memory[l]);
                z.set_lane(l, drive_substep(m, z.lane(l), targets[l], targets[l], h, enabled[l]));
                memory[l] = sin_cos_memory();
            }
        }
    }
    memory
}

/// [`crate::dynamics::sin_cos_memo`] on a lane's own memory.
#[inline(always)]
fn recall(memory: &mut Memory, theta: f64) -> (f64, f64) {
    if memory.0 == theta {
        return (memory.1, memory.2);
    }
    let (s, c) = theta.sin_cos();
    *memory = (theta, s, c);
    (s, c)
}

