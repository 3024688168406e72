//! The four-lane path (`env_core::lanes`) against the scalar path it
//! replaces: bit for bit, in every branch of a substep (sliding, stuck,
//! breakaway, reversal, the soft-limit switch, the rail's ends, stage angle
//! steps beyond the series), with randomized models and every observer.

use env_core::dynamics::State;
use env_core::lanes::{covers, step_four};
use env_core::observation::ObsKind;
use env_core::sim::{step_env, EnvSlot};
use env_core::{EffectId, InitialState, Kick, Layout, Model, Profile, Scenario};

mod common;
use common::{report_lqr, Observed};

/// The command of lane `l` at period `k`: lane 0 balances with the report's
/// LQR (stick-slip at every reversal, kicks), lane 1 drives a swing with a
/// square wave about breakaway, lane 2 pushes hard one way from a fast start
/// (past the soft limit, into the rail's end), lane 3 sends nothing (the
/// cart stuck while the pendulum swings).
fn command(l: usize, k: usize, reading: &[f64; 4]) -> f64 {
    match l {
        0 => report_lqr(reading),
        1 => {
            if (k / 140).is_multiple_of(2) {
                2.4
            } else {
                -2.4
            }
        }
        2 => 6.0,
        _ => 0.0,
    }
}

/// What the branches a test must reach have been seen to do, over the run.
#[derive(Default, Debug)]
struct Seen {
    stuck: usize,
    moving: usize,
    past_soft_limit: usize,
    at_rail_end: usize,
    fast_swing: usize,
}

impl Seen {
    fn record(&mut self, m: &Model, s: &State) {
        self.stuck += usize::from(s.x_dot_m_s == 0.0);
        self.moving += usize::from(s.x_dot_m_s != 0.0);
        self.past_soft_limit += usize::from(s.x_m.abs() >= m.soft_limit_m);
        self.at_rail_end += usize::from(s.x_m.abs() >= m.rail_half_length_m);
        // a stage angle step beyond the series' 0.05 rad at 1 ms substeps
        self.fast_swing += usize::from(s.theta_dot_rad_s.abs() > 50.0 / 1.0);
    }
}

/// Four lanes through `step_four` and four copies through `step_env`, on
/// `profile`; every period's states, readings and applied commands compared
/// bit for bit.
fn compare_four(profile: &Profile, seed: u64) -> Seen {
    compare_four_under(profile, seed, command)
}

/// [`compare_four`] under `command(lane, period, reading)`.
fn compare_four_under(profile: &Profile, seed: u64, mut command: impl FnMut(usize, usize, &[f64; 4]) -> f64) -> Seen {
    let model = Model::from_profile(profile).unwrap();
    assert!(covers(&model), "the lanes do not cover {}", profile.name);
    let starts = [[0.02, 0.0, 0.1, 0.0], [0.0, 0.0, 2.0, 0.0], [0.3, 3.0, 0.3, 0.0], [0.1, 0.0, 3.0, 0.0]];
    let scenario = Scenario {
        initial: InitialState::fixed([0.0; 4]),
        kicks: vec![Kick { time_s: 3.0, delta_theta_dot_rad_s: 0.6 }, Kick { time_s: 6.0, delta_theta_dot_rad_s: -60.0 }],
    };
    let mut lanes: Vec<EnvSlot> = (0..4).map(|l| EnvSlot::new(model, seed + l as u64)).collect();
    let mut alone = lanes.clone();
    let mut z: Vec<State> = starts.iter().map(|s| State::from_array(*s)).collect();
    let mut w = z.clone();
    let mut readings = [[0.0; 4]; 4];
    let mut seen = Seen::default();
    for k in 0..2000 {
        let u: [f64; 4] = std::array::from_fn(|l| command(l, k, &readings[l]));
        let [a, b, c, d] = &mut lanes[..] else { unreachable!() };
        let [za, zb, zc, zd] = &mut z[..] else { unreachable!() };
        let out = step_four([a, b, c, d], [za, zb, zc, zd], u, &scenario);
        for l in 0..4 {
            let expected = step_env(&mut alone[l], &mut w[l], u[l], &scenario);
            assert_eq!(out[l], expected, "lane {l}, period {k}: reading");
            assert_eq!(z[l], w[l], "lane {l}, period {k}: state");
            assert_eq!(lanes[l].applied.to_bits(), alone[l].applied.to_bits(), "lane {l}, period {k}: applied");
            assert_eq!(lanes[l].steps, alone[l].steps);
            seen.record(&model, &z[l]);
            readings[l] = out[l];
        }
    }
    seen
}

#[test]
fn four_lanes_equal_four_lone_envs_bit_for_bit_in_every_branch() {
    for seed in [1, 2, 3] {
        let seen = compare_four(&Profile::report_rig(), seed);
        assert!(seen.stuck > 100 && seen.moving > 100, "seed {seed}: no stick-slip to compare: {seen:?}");
        assert!(seen.past_soft_limit > 10, "seed {seed}: never past the soft limit: {seen:?}");
        assert!(seen.at_rail_end > 10, "seed {seed}: never at a rail end: {seen:?}");
        assert!(seen.fast_swing > 0, "seed {seed}: no stage step beyond the series: {seen:?}");
    }
}

/// Commands drawn afresh every period over the rig's +-12 A, as a policy
/// exploring from scratch sends them: the cart reverses inside a substep
/// every few periods, then stays held for the rest of it, breaks away again
/// inside it, or reverses twice, which the lanes take in vector arithmetic
/// where they can and on the scalar path where they cannot.
#[test]
fn four_lanes_equal_lone_envs_under_random_commands() {
    use rand::{RngExt, SeedableRng};
    for seed in [1, 2] {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let seen = compare_four_under(&Profile::report_rig(), seed, |_, _, _| rng.random_range(-12.0..12.0));
        assert!(seen.stuck > 100 && seen.moving > 1000, "seed {seed}: {seen:?}");
    }
}

/// Single periods from states drawn near the stick-slip switches: a cart
/// creeping at a few mm/s (it stops inside the first substeps) under a
/// pendulum swinging up to 30 rad/s, whose reaction can break the cart away
/// again or make it reverse twice within one substep: the lanes' second
/// pass after a stop (held, breaking away, or left to the scalar path when
/// it would cut again) against lone envs, bit for bit.
#[test]
fn four_lanes_equal_lone_envs_from_starts_at_the_stick_slip_switches() {
    use rand::{RngExt, SeedableRng};
    let model = Model::from_profile(&Profile::report_rig()).unwrap();
    let scenario = Scenario { initial: InitialState::fixed([0.0; 4]), kicks: vec![] };
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
    for group in 0..20_000u64 {
        let draw = |rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
            let xd = rng.random_range(-0.01..0.01) * if rng.random_bool(0.1) { 0.0 } else { 1.0 };
            State::from_array([rng.random_range(-0.3..0.3), xd, rng.random_range(-3.2..3.2), rng.random_range(-30.0..30.0)])
        };
        let starts: [State; 4] = std::array::from_fn(|_| draw(&mut rng));
        let u: [f64; 4] = std::array::from_fn(|_| rng.random_range(-12.0..12.0));
        let mut lanes: Vec<EnvSlot> = (0..4).map(|l| EnvSlot::new(model, group * 4 + l)).collect();
        let mut alone = lanes.clone();
        let (mut z, mut w) = (starts, starts);
        let [a, b, c, d] = &mut lanes[..] else { unreachable!() };
        let [za, zb, zc, zd] = &mut z;
        let out = step_four([a, b, c, d], [za, zb, zc, zd], u, &scenario);
        for l in 0..4 {
            let expected = step_env(&mut alone[l], &mut w[l], u[l], &scenario);
            assert_eq!(out[l], expected, "group {group} lane {l} from {:?} under {} A: reading", starts[l], u[l]);
            assert_eq!(z[l], w[l], "group {group} lane {l} from {:?} under {} A: state", starts[l], u[l]);
        }
    }
}

#[test]
fn four_lanes_equal_lone_envs_on_the_voltage_drive_and_without_dry_friction() {
    let mut voltage = Profile::report_rig();
    voltage.actuation = env_core::Actuation::Voltage;
    let mut frictionless = Profile::report_rig();
    for e in [EffectId::Coulomb, EffectId::Stiction] {
        frictionless.set_on(e, false);
    }
    for p in [voltage, frictionless] {
        let seen = compare_four(&p, 7);
        assert!(seen.moving > 1000, "{}: {seen:?}", p.name);
    }
}

/// With the amplifier's lag on, the lanes carry its output across substeps
/// and periods (and into the scalar fallback, where the soft-limit switch
/// splits a substep) bit for bit: at the catalog's 1 ms, about a substep,
/// and at 20 ms, four periods.
#[test]
fn four_lanes_equal_lone_envs_with_the_amplifier_lag_on() {
    for tau_s in [1e-3, 0.02] {
        let mut lag = Profile::report_rig();
        lag.set_on(EffectId::AmpLag, true);
        lag.set("effects.amp_lag.amp_time_constant_s", tau_s).unwrap();
        let seen = compare_four(&lag, 11);
        assert!(seen.stuck > 100 && seen.moving > 100, "lag {tau_s} s: {seen:?}");
        assert!(seen.past_soft_limit > 10 && seen.at_rail_end > 10, "lag {tau_s} s: {seen:?}");
    }
}

/// A randomized batch of 13 envs (three groups of four and one env alone)
/// with an observer, stepped with the lanes on and off.
/// Every period's states, readings and observer outputs, env after env.
type Run = (Vec<[f64; 4]>, Vec<[f64; 4]>, Vec<[f64; 4]>);

fn batch_run(kind: ObsKind, lanes: bool) -> Run {
    let mut p = Profile::report_rig();
    p.set_randomize("rig.cart_mass_kg", 1.0, 1.6).unwrap();
    p.set_randomize("effects.coulomb.coulomb_n", 3.0, 5.7).unwrap();
    // every effect with per-lane terms on, at values that differ per env
    for e in [EffectId::AmpLag, EffectId::Stribeck, EffectId::PivotCoulomb] {
        p.set_on(e, true);
    }
    p.set_randomize("effects.amp_lag.amp_time_constant_s", 5e-4, 0.01).unwrap();
    p.set_randomize("effects.stribeck.stribeck_velocity_m_s", 0.005, 0.05).unwrap();
    p.set_randomize("effects.pivot_coulomb.pivot_coulomb_n_m", 0.0, 0.002).unwrap();
    let sc = Scenario {
        initial: InitialState { low: [-0.1, -0.2, -0.3, -0.5], high: [0.1, 0.2, 0.3, 0.5] },
        kicks: vec![Kick { time_s: 1.0, delta_theta_dot_rad_s: 1.5 }],
    };
    let n = 13;
    let mut b = Observed::new(p, sc, n, 11, kind, Layout::Raw);
    b.set_lanes(lanes);
    let (mut states, mut readings, mut seen) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..1500 {
        let u: Vec<f64> = (0..n).map(|i| command(i % 4, k, &b.reading(i))).collect();
        b.step(&u);
        if k % 500 == 499 {
            b.tb.reset_env(k % n, None).unwrap();
        }
        for i in 0..n {
            states.push(b.state(i).to_array());
            readings.push(b.reading(i));
            seen.push(b.observer(i).current());
        }
    }
    (states, readings, seen)
}

#[test]
fn a_batch_is_the_same_bits_with_the_lanes_on_and_off() {
    for kind in [ObsKind::Measured, ObsKind::State, ObsKind::Estimate, ObsKind::History { k: 3 }] {
        let on = batch_run(kind, true);
        let off = batch_run(kind, false);
        assert!(on.0 == off.0, "{kind:?}: states differ");
        assert!(on.1 == off.1, "{kind:?}: readings differ");
        assert!(on.2 == off.2, "{kind:?}: observer outputs differ");
    }
}

/// The effects whose terms call a library function (the pivot's dry
/// torque through `tanh`, the Stribeck curve through `exp`) run in the
/// lanes, lane by lane for those terms, bit for bit (lanes whose values
/// differ: `a_batch_is_the_same_bits_with_the_lanes_on_and_off`).
#[test]
fn four_lanes_equal_lone_envs_with_pivot_dry_friction_and_stribeck_on() {
    let mut pivot = Profile::report_rig();
    pivot.set_on(EffectId::PivotCoulomb, true);
    let mut stribeck = Profile::report_rig();
    stribeck.set_on(EffectId::Stribeck, true);
    let mut all = stribeck.clone();
    all.set_on(EffectId::PivotCoulomb, true);
    all.set_on(EffectId::AmpLag, true);
    for p in [pivot, stribeck, all] {
        let seen = compare_four(&p, 5);
        assert!(seen.stuck > 100 && seen.moving > 100, "{}: {seen:?}", p.name);
    }
}

#[test]
fn only_the_reference_arithmetic_keeps_a_model_off_the_lanes() {
    let mut every = Profile::report_rig();
    for e in [EffectId::AmpLag, EffectId::Stribeck, EffectId::PivotCoulomb] {
        every.set_on(e, true);
    }
    for p in [&Profile::report_rig(), &every] {
        assert!(covers(&Model::from_profile(p).unwrap()), "{:?} should be covered", p.name);
    }
    let on_reference = env_core::dynamics::with_reference_path(|| covers(&Model::from_profile(&Profile::report_rig()).unwrap()));
    assert!(!on_reference, "the reference path must stay scalar");
}
