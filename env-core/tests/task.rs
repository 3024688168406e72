//! The task spec and the task batch: reward, termination, action scaling,
//! autoreset, against closed forms and against the bare physics batch.

use env_core::observation::{Layout, ObsKind};
use env_core::{
    ActionSpec, ActionUnits, Autoreset, Batch, Cause, EffectId, InitialState, Kick, Profile, Reference, StepError, StepOut, TaskBatch,
    TaskKind, TaskSpec, Termination,
};

/// The task's default contract on `profile` with `max_steps` for its episode.
fn spec(kind: TaskKind, profile: &Profile, max_steps: u64) -> TaskSpec {
    let mut s = TaskSpec::default_on(kind, profile).unwrap();
    s.termination.max_steps = max_steps;
    s
}

/// `TaskSpec::default_on` is the env card's contract: the report's numbers
/// (12 A or 36 V amplifier range, 0.5 m soft limit, 200 Hz) and each task's
/// defaults, clipping only while the amplifier saturates, and a clear error
/// for a profile the envs cannot drive.
#[test]
fn default_on_is_the_cards_contract_on_the_profile() {
    let p = Profile::report_rig();
    let b = TaskSpec::default_on(TaskKind::Balance, &p).unwrap();
    assert_eq!(b.action, ActionSpec { units: ActionUnits::Normalized, low: -1.0, high: 1.0, scale: 12.0, clip: true });
    assert_eq!((b.observation.kind, b.observation.layout, b.observation.command_limit), (ObsKind::Measured, Layout::Raw, 12.0));
    assert_eq!(b.termination, Termination { max_angle_rad: 0.5, x_limit_m: 0.5, max_steps: 2000 });
    assert_eq!(b.scenario.kicks.len(), 2);
    assert_eq!((b.reference, b.reward_command_limit, b.period_s), (None, 12.0, 0.005));
    let t = TaskSpec::default_on(TaskKind::Track, &p).unwrap();
    assert_eq!((t.termination.max_steps, t.reference), (4000, Some(Reference { amplitude_m: 0.2, period_s: 8.0 })));
    let w = TaskSpec::default_on(TaskKind::SwingUp, &p).unwrap();
    assert_eq!((w.termination.max_angle_rad, w.observation.layout), (f64::INFINITY, Layout::Trig));
    assert!(w.scenario.initial.low[2] > 3.0, "SwingUp starts hanging");

    let mut v = Profile::report_rig();
    v.actuation = env_core::Actuation::Voltage;
    v.set_on(EffectId::Saturation, false);
    let vb = TaskSpec::default_on(TaskKind::Balance, &v).unwrap();
    assert_eq!((vb.action.scale, vb.action.clip, vb.reward_command_limit), (36.0, false, 36.0));

    let mut short = Profile::report_rig();
    short.set("effects.soft_limit.soft_limit_m", 0.3).unwrap();
    assert_eq!(TaskSpec::default_on(TaskKind::Balance, &short).unwrap().termination.x_limit_m, 0.3);
    // Track's 0.2 m sine must stay inside the soft limit
    short.set("effects.soft_limit.soft_limit_m", 0.15).unwrap();
    assert_eq!(TaskSpec::default_on(TaskKind::Track, &short).unwrap_err().field, "reference_amplitude_m");

    let mut f = Profile::report_rig();
    f.actuation = env_core::Actuation::Force;
    let e = TaskSpec::default_on(TaskKind::Balance, &f).unwrap_err();
    assert_eq!(e.field, "actuation");
    assert!(e.to_string().contains("\"current\" or \"voltage\""), "{e}");
}

/// Output buffers of `n` envs with rows of `w`.
struct Bufs {
    obs: Vec<f32>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    cause: Vec<u8>,
    final_obs: Vec<f32>,
}

impl Bufs {
    fn new(n: usize, w: usize) -> Bufs {
        Bufs {
            obs: vec![0.0; n * w],
            reward: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            cause: vec![0; n],
            final_obs: vec![f32::NAN; n * w],
        }
    }

    fn out(&mut self, with_final: bool) -> StepOut<'_> {
        StepOut {
            obs: &mut self.obs,
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            cause: &mut self.cause,
            final_obs: if with_final { Some(&mut self.final_obs) } else { None },
        }
    }
}

#[test]
fn reward_is_the_cards_formula_at_closed_form_points() {
    let p = Profile::report_rig();
    let s = spec(TaskKind::Balance, &p, 2000);
    assert_eq!(s.reward(0.0, 0.0, 0.0, 0.0, 0.0), 1.0); // upright, centred, no effort
    assert!(s.reward(0.0, std::f64::consts::PI, 0.0, 0.0, 0.0).abs() < 1e-15); // hanging
    assert!((s.reward(0.5, 0.0, 0.0, 0.0, 0.0) - 0.5).abs() < 1e-15); // at the soft limit: centre factor 0.5
    assert!((s.reward(0.0, 0.0, 0.0, 12.0, 0.0) - 0.9).abs() < 1e-15); // full command: effort factor 0.9
    assert!((s.reward(0.0, 0.0, 0.0, -30.0, 0.0) - 0.9).abs() < 1e-15); // beyond: capped
    let half = std::f64::consts::FRAC_PI_2;
    assert!((s.reward(0.25, half, 0.0, 6.0, 0.0) - 0.5 * 0.875 * 0.975).abs() < 1e-15);
    // Track scores the error to x_ref(t) = 0.2 sin(2 pi t / 8): at t = 2 s, x_ref = 0.2
    let t = spec(TaskKind::Track, &p, 4000);
    assert!((t.reward(0.2, 0.0, 0.0, 0.0, 2.0) - 1.0).abs() < 1e-15);
    // 2.5 cm off: narrow 0.25, wide 0.5 * 0.01
    assert!((t.reward(0.2 - 0.025, 0.0, 0.0, 0.0, 2.0) - (1.0 - 0.5 * (0.25 + 0.005))).abs() < 1e-12);
    // 12.5 cm off: the narrow term capped, the wide one still pulling (0.5 * 0.25)
    assert!((t.reward(0.2 - 0.125, 0.0, 0.0, 0.0, 2.0) - (1.0 - 0.5 * 1.125)).abs() < 1e-12);
    assert!(t.reward(0.2 - 0.2, 0.0, 0.0, 0.0, 2.0) < t.reward(0.2 - 0.1, 0.0, 0.0, 0.0, 2.0));
    assert!((t.reward(0.2 - 0.3, 0.0, 0.0, 0.0, 2.0) - 0.25).abs() < 1e-12); // beyond 0.25 m: both capped
    // only SwingUp scores the pendulum's speed: 1 - 0.5 min((theta_dot / 5)^2, 1)
    assert_eq!(s.reward(0.0, 0.0, 4.0, 0.0, 0.0), 1.0);
    let w = spec(TaskKind::SwingUp, &p, 2000);
    assert!((w.reward(0.0, 0.0, 2.5, 0.0, 0.0) - 0.875).abs() < 1e-15);
    assert!((w.reward(0.0, 0.0, -9.0, 0.0, 0.0) - 0.5).abs() < 1e-15); // capped
    assert_eq!(w.reward(0.0, 0.0, 0.0, 0.0, 0.0), 1.0);
    assert_eq!(t.extra_width(), 2);
    let mut row = [0f32; 2];
    t.write_extra(2.0, &mut row);
    assert_eq!(row[0], 0.2f32);
    assert!(row[1].abs() < 1e-7, "at the crest the reference stands still");
    t.write_extra(0.0, &mut row);
    assert_eq!(row, [0.0, (0.2 * 2.0 * std::f64::consts::PI / 8.0) as f32]);
    // the rate is the derivative of x_ref (central difference)
    let h = 1e-6;
    let r = t.reference.unwrap();
    for t_s in [0.3, 1.7, 5.1] {
        let fd = (r.at(t_s + h) - r.at(t_s - h)) / (2.0 * h);
        assert!((fd - r.rate_m_s(t_s)).abs() < 1e-8);
    }
}

#[test]
fn termination_names_the_angle_first_then_the_soft_limit_and_truncation_last() {
    let term = Termination { max_angle_rad: 0.5, x_limit_m: 0.5, max_steps: 10 };
    assert_eq!(term.terminated_by(0.0, 0.5), None); // strictly beyond the angle
    assert_eq!(term.terminated_by(0.0, -0.500001), Some(Cause::Angle));
    assert_eq!(term.terminated_by(-0.5, 0.0), Some(Cause::SoftLimit)); // at the limit
    assert_eq!(term.terminated_by(0.7, 0.7), Some(Cause::Angle));
    assert_eq!(term.outcome(0.0, 0.0, 9), (false, false, None));
    assert_eq!(term.outcome(0.0, 0.0, 10), (false, true, Some(Cause::TimeLimit)));
    assert_eq!(term.outcome(0.6, 0.0, 10), (true, true, Some(Cause::SoftLimit)));
    assert_eq!(term.terminated_by(f64::NAN, 0.0), None, "a NaN reading never terminates: the batch reports divergence");
}

#[test]
fn actions_are_clipped_only_while_saturating_and_nan_is_refused() {
    let clip = ActionSpec::new(ActionUnits::Normalized, 12.0, true).unwrap();
    assert_eq!(clip.command(0, 1.5).unwrap(), 12.0);
    assert_eq!(clip.command(0, -0.5).unwrap(), -6.0);
    assert!(matches!(clip.command(3, f64::NAN), Err(StepError::NonFinite { index: 3, .. })));
    assert!(matches!(clip.command(3, f64::INFINITY), Err(StepError::NonFinite { index: 3, .. })));
    let free = ActionSpec::new(ActionUnits::Normalized, 12.0, false).unwrap();
    assert_eq!(free.command(0, 1.5).unwrap(), 18.0);
    let physical = ActionSpec::new(ActionUnits::Physical, 4.0, true).unwrap();
    assert_eq!((physical.low, physical.high, physical.command(0, 5.0).unwrap()), (-4.0, 4.0, 4.0));
    assert!(ActionSpec::new(ActionUnits::Normalized, 0.0, true).is_err());
    assert!(ActionSpec::new(ActionUnits::Physical, f64::NAN, true).is_err());
}

#[test]
fn validate_names_the_field() {
    let p = Profile::report_rig();
    let mut s = spec(TaskKind::Track, &p, 100);
    s.reference = Some(Reference { amplitude_m: 0.6, period_s: 8.0 });
    assert_eq!(s.validate().unwrap_err().field, "reference_amplitude_m");
    let mut s = spec(TaskKind::Balance, &p, 100);
    s.termination.max_angle_rad = f64::NAN;
    assert_eq!(s.validate().unwrap_err().field, "max_angle_rad");
    let mut s = spec(TaskKind::Balance, &p, 0);
    assert_eq!(s.validate().unwrap_err().field, "max_episode_steps");
    s.termination.max_steps = 1;
    s.scenario.kicks = vec![Kick { time_s: f64::NAN, delta_theta_dot_rad_s: 0.1 }];
    assert_eq!(s.validate().unwrap_err().field, "kicks[0].time_s");
}

/// The task batch steps exactly the physics batch, and scores the true state.
#[test]
fn task_batch_is_the_physics_batch_plus_the_spec() {
    let p = Profile::report_rig();
    let s = spec(TaskKind::Balance, &p, 10_000);
    let n = 70; // above the parallel chunk
    let mut tb = TaskBatch::new(p.clone(), s.clone(), n, 9, Autoreset::Off).unwrap();
    let mut b = Batch::new(p, s.scenario.clone(), n, 9).unwrap();
    let mut bufs = Bufs::new(n, tb.width());
    for k in 0..400 {
        let a: Vec<f64> = (0..n).map(|i| (((i * 7 + k) % 11) as f64 - 5.0) / 4.0).collect();
        let cmds: Vec<f64> = a.iter().map(|v| v.clamp(-1.0, 1.0) * 12.0).collect();
        tb.step(&a, bufs.out(false)).unwrap();
        b.step(&cmds).unwrap();
        for i in 0..n {
            assert_eq!(tb.batch().state(i), b.state(i));
            // the measured row is the engine's reading, clipped to the bounds (none is reached here)
            let row = b.observation(i).map(|v| v as f32);
            assert_eq!(&bufs.obs[i * 4..i * 4 + 4], &row);
            let st = b.state(i);
            let t = (k + 1) as f64 * 0.005;
            assert_eq!(bufs.reward[i], s.reward(st.x_m, st.theta_rad, st.theta_dot_rad_s, b.slot(i).applied, t));
            let (te, tr, c) = s.termination.outcome(st.x_m, st.theta_rad, (k + 1) as u64);
            assert_eq!((bufs.terminated[i], bufs.truncated[i], bufs.cause[i]), (te, tr, Cause::code(c)));
        }
    }
    assert!(bufs.terminated.iter().any(|&t| t), "some of these bang-bang runs fall");
}

#[test]
fn a_bad_action_or_buffer_changes_nothing() {
    let p = Profile::report_rig();
    let mut tb = TaskBatch::new(p.clone(), spec(TaskKind::Balance, &p, 100), 3, 0, Autoreset::NextStep).unwrap();
    let mut bufs = Bufs::new(3, 4);
    let e = tb.step(&[0.0, f64::NAN, 0.0], bufs.out(false)).unwrap_err();
    assert!(e.to_string().starts_with("action[1]: must be a finite number"), "{e}");
    assert!(tb.step(&[0.0; 2], bufs.out(false)).is_err());
    assert!((0..3).all(|i| tb.batch().slot(i).steps == 0));
    assert!(bufs.obs.iter().all(|&v| v == 0.0));
}

#[test]
fn next_step_autoreset_resets_instead_of_stepping_and_same_step_keeps_the_final_row() {
    let p = Profile::report_rig();
    let s = spec(TaskKind::SwingUp, &p, 5);
    let w = 5;
    let mut next = TaskBatch::new(p.clone(), s.clone(), 2, 4, Autoreset::NextStep).unwrap();
    let mut same = TaskBatch::new(p.clone(), s.clone(), 2, 4, Autoreset::SameStep).unwrap();
    let (mut bn, mut bs) = (Bufs::new(2, w), Bufs::new(2, w));
    for _ in 0..5 {
        next.step(&[0.3, -0.3], bn.out(false)).unwrap();
        same.step(&[0.3, -0.3], bs.out(true)).unwrap();
    }
    assert!(bn.truncated.iter().all(|&t| t) && bs.truncated.iter().all(|&t| t));
    assert_eq!(bn.cause, vec![Cause::TimeLimit as u8; 2]);
    // same-step: the row returned is the reset one, the last one is in final_obs
    assert_eq!(bs.final_obs, bn.obs);
    assert!((0..2).all(|i| same.batch().slot(i).steps == 0));
    // next-step: the following step resets (action ignored), reward 0, flags false
    next.step(&[f64::NAN, f64::NAN], bn.out(false)).unwrap();
    assert_eq!(bn.reward, vec![0.0; 2]);
    assert!(!bn.truncated[0] && !bn.terminated[0] && bn.cause == vec![0; 2]);
    assert_eq!(bn.obs, bs.obs, "both show the reset row of the same stream");
    assert!((0..2).all(|i| next.batch().slot(i).steps == 0));
    // and the next step runs again in both, identically
    next.step(&[0.1, 0.1], bn.out(false)).unwrap();
    same.step(&[0.1, 0.1], bs.out(true)).unwrap();
    assert_eq!(bn.obs, bs.obs);
    assert_eq!(bn.reward, bs.reward);
}

#[test]
fn a_diverging_env_is_an_error_naming_it_and_the_buffers_keep_the_last_step() {
    let mut p = Profile::report_rig();
    // the Python suite's unstable profile (tests/test_bad_input.py)
    for (k, v) in [
        ("rig.control_period_s", 0.5),
        ("rig.substeps", 1.0),
        ("rig.cart_mass_kg", 0.001),
        ("rig.pendulum_mass_kg", 100.0),
        ("effects.saturation.max_current_a", 1000.0),
    ] {
        p.set(k, v).unwrap();
    }
    p.set_on(EffectId::SoftLimit, false);
    let mut s = spec(TaskKind::SwingUp, &p, 100_000);
    s.termination.x_limit_m = 1e9; // no soft-limit termination: run on until it diverges
    s.scenario.initial = InitialState::fixed([0.0, 0.0, 3.0, 0.0]);
    let mut tb = TaskBatch::new(p, s, 1, 0, Autoreset::Off).unwrap();
    let mut bufs = Bufs::new(1, 5);
    let err = (0..500).find_map(|k| tb.step(&[if k % 2 == 0 { 1.0 } else { -1.0 }], bufs.out(false)).err());
    match err {
        Some(env_core::Error::Step(StepError::Diverged { env: 0, .. })) => {}
        other => panic!("expected divergence of env 0, got {other:?}"),
    }
    assert!(bufs.obs.iter().all(|v| v.is_finite()) && bufs.reward[0].is_finite());
}

/// The parallel scoring and observation passes give the same buffers on 1
/// and 2 threads, through next-step autoresets.
#[test]
fn task_batch_is_bit_identical_on_one_and_two_threads() {
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let p = Profile::report_rig();
            let mut tb = TaskBatch::new(p.clone(), spec(TaskKind::Track, &p, 150), 600, 5, Autoreset::NextStep).unwrap();
            let mut bufs = Bufs::new(600, tb.width());
            let mut all = Vec::new();
            for k in 0..400 {
                let a: Vec<f64> = (0..600).map(|i| (((i + 3 * k) % 9) as f64 - 4.0) / 3.0).collect();
                tb.step(&a, bufs.out(false)).unwrap();
                all.extend(bufs.obs.iter().map(|v| v.to_bits() as u64));
                all.extend(bufs.reward.iter().map(|v| v.to_bits()));
                all.extend(bufs.cause.iter().map(|&c| c as u64));
            }
            all
        })
    };
    assert_eq!(run(1), run(2));
}

/// The observer can run on another profile than the simulated rig's (the one
/// a deployed policy's observer is built on): the physics stays the rig's,
/// only the estimate changes, and naming the rig's own profile changes nothing.
#[test]
fn an_observer_profile_changes_the_estimate_and_not_the_physics() {
    let nominal = Profile::report_rig();
    let mut rig = nominal.clone();
    rig.set("effects.stiction.breakaway_n", 8.57).unwrap();
    rig.set("effects.coulomb.coulomb_n", 7.935).unwrap();
    rig.set("effects.viscous.rail_viscous_n_s_per_m", 7.70).unwrap();
    let with = |observer_profile: Option<Profile>| {
        let mut s = spec(TaskKind::Balance, &rig, 400);
        s.observation.kind = ObsKind::Estimate;
        s.observation.observer_profile = observer_profile;
        let mut tb = TaskBatch::new(rig.clone(), s, 1, 3, Autoreset::Off).unwrap();
        let w = tb.width();
        let mut bufs = Bufs::new(1, w);
        let mut rows = Vec::new();
        let mut states = Vec::new();
        for k in 0..300 {
            // A command that makes the cart stick and slip: friction levels matter.
            let a = if (k / 40) % 2 == 0 { 0.35 } else { -0.35 };
            tb.step(&[a], bufs.out(false)).unwrap();
            rows.extend_from_slice(&bufs.obs);
            states.push(tb.batch().state(0).to_array());
        }
        (rows, states)
    };
    let (own_rows, own_states) = with(None);
    let (same_rows, same_states) = with(Some(rig.clone()));
    let (nom_rows, nom_states) = with(Some(nominal.clone()));
    assert_eq!(own_rows, same_rows, "the rig's own profile as observer profile is the default");
    assert_eq!(own_states, same_states);
    assert_eq!(own_states, nom_states, "the observer must not change the physics");
    let diff = own_rows.iter().zip(&nom_rows).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(diff > 1e-3, "an estimator on other friction levels estimates otherwise (largest difference {diff})");
}
