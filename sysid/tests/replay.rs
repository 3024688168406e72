//! Replay: the mode chosen for a log, restart points at rest, and a correct
//! model reproducing its own data to within the sensor noise.

mod common;

use common::refsim::{mix_log, RigParams};
use env_core::{Actuation, Profile};
use sysid::gap;
use sysid::{local_start, predict_segment, replay_model, rest_starts, segments4, ReplayMode, TimeSeries, REST_HALF_WIDTH};
use sysid::{synthesize, truth_profile, Excitation, SynthSpec};

#[test]
fn hanging_runs_free_and_balancing_logs_shoot() {
    let p = Profile::report_rig();
    let truth = truth_profile(&p, &[]).unwrap();
    let hanging = synthesize(&truth, &SynthSpec::open_loop(Excitation::Steps, 10.0, Actuation::Current)).unwrap();
    assert_eq!(ReplayMode::auto(&hanging, 40), ReplayMode::Free);
    let balancing = synthesize(&truth, &SynthSpec::balance(10.0)).unwrap();
    assert_eq!(ReplayMode::auto(&balancing, 40), ReplayMode::Shooting { horizon: 40 });
}

#[test]
fn restarts_are_at_rest() {
    let truth = truth_profile(&Profile::report_rig(), &[]).unwrap();
    let log = synthesize(&truth, &SynthSpec::open_loop(Excitation::Mix, 30.0, Actuation::Current)).unwrap();
    let starts = rest_starts(&log, 1000);
    assert!(starts.len() >= 4, "{starts:?}");
    assert_eq!(starts[0], 0);
    for s in &starts[1..] {
        let w = &log.x_m[s - REST_HALF_WIDTH..=s + REST_HALF_WIDTH];
        assert!(w.iter().all(|x| *x == log.x_m[*s]), "cart moves around restart {s}");
    }
}

#[test]
fn the_true_model_reproduces_its_data_to_the_noise() {
    let truth = truth_profile(&Profile::report_rig(), &[]).unwrap();
    for spec in [SynthSpec::open_loop(Excitation::Mix, 20.0, Actuation::Current), SynthSpec::balance(20.0)] {
        let log = synthesize(&truth, &spec).unwrap();
        let mode = ReplayMode::auto(&log, 40);
        let exp = TimeSeries::new(log, mode, &truth);
        let g = gap(&exp, &truth);
        let x = g.channel("x_m").unwrap();
        let th = g.channel("theta_rad").unwrap();
        eprintln!("{mode:?}: x {x:?} theta {th:?}");
        // Within a few encoder counts and a few times the 0.5 mrad angle noise.
        assert!(x.rms < 5.0 * 0.000327, "x {x:?}");
        assert!(th.rms < 10.0 * 0.0005, "theta {th:?}");
    }
}

#[test]
fn hanging_rest_on_the_seam_reads_as_one_angle_near_pi() {
    // The engine's first samples flip between +3.14 and -3.14.
    let log = mix_log(&RigParams::thesis(), 2.0, 3);
    assert!(log.theta_rad[..50].iter().any(|t| *t > 3.0) && log.theta_rad[..50].iter().any(|t| *t < -3.0), "no seam flips");
    let exp = TimeSeries::new(log, ReplayMode::Free, &Profile::report_rig());
    let s = exp.start0.unwrap();
    assert!(std::f64::consts::PI - s[2].abs() < 0.003, "theta0 {}", s[2]);
    assert!(s[3].abs() < 0.02, "spurious theta_dot0 {} rad/s", s[3]);
    assert_eq!(s[1], 0.0, "cart at rest");
}

/// The four-lane runs of a segment (what each Gauss-Newton step's Jacobian
/// uses) are the one-by-one runs, bit for bit: on a balancing log with taps
/// (a moving cart that reverses and sticks) and on an open-loop mix (rest,
/// breakaway, coasting), with the nominal model, with every effect whose
/// terms the lanes take lane by lane on (amplifier lag, Stribeck, the
/// pivot's dry friction), and on the reference arithmetic, which the lanes
/// leave to the scalar path.
#[test]
fn four_starts_at_once_run_as_four_segments_bit_for_bit() {
    let truth = RigParams::thesis();
    let logs = [common::refsim::balance_log(&truth, 6.0, &common::refsim::default_taps(6.0), 1), mix_log(&truth, 6.0, 2)];
    let nominal = Profile::report_rig();
    let mut every = nominal.clone();
    for e in [env_core::EffectId::AmpLag, env_core::EffectId::Stribeck, env_core::EffectId::PivotCoulomb] {
        every.set_on(e, true);
    }
    for (name, profile, reference) in [("nominal", &nominal, false), ("every effect", &every, false), ("reference", &nominal, true)] {
        let model = replay_model(profile).unwrap();
        let compare = || {
            assert_eq!(env_core::lanes::covers(&model), !reference, "{name}");
            compare_segments(name, &model, &logs);
        };
        if reference {
            env_core::dynamics::with_reference_path(compare);
        } else {
            compare();
        }
    }
}

/// [`segments4`] against four [`segment`] runs from nudged starts, every 97th sample of each log.
fn compare_segments(name: &str, model: &env_core::Model, logs: &[sysid::Log]) {
    for log in logs {
        for start in (0..log.len() - 40).step_by(97) {
            let m = local_start(model, log, start);
            let nudge = |j: usize, d: f64| {
                let mut v = m;
                v[j] += d;
                v
            };
            let starts = [nudge(2, 1e-4), nudge(3, 1e-3), nudge(0, 1e-4), nudge(1, 0.05)];
            let four = segments4(model, log, start, start + 40, starts);
            for (k, s0) in starts.iter().enumerate() {
                let (x, th) = predict_segment(model, log, start, start + 40, *s0);
                let bits = |v: &[f64]| v.iter().map(|e| e.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&four[k].0), bits(&x), "{name}: x of lane {k} at sample {start}");
                assert_eq!(bits(&four[k].1), bits(&th), "{name}: theta of lane {k} at sample {start}");
            }
        }
    }
}

/// Segments fitted four at a time in lockstep (their base and line-search
/// runs side by side in the lanes) are the one-by-one fits, bit for bit:
/// the fitted starts and predictions, on a balancing log with taps, with
/// the nominal model and with one that lacks Coulomb friction (its fits
/// take more steps and halve some), groups of four, of three, and with a
/// shorter last segment (which runs by itself).
#[test]
fn segments_fitted_four_at_a_time_are_the_one_by_one_fits_bit_for_bit() {
    use sysid::{refine_group, refine_segment, Anchor, SegmentJob};
    let log = common::refsim::balance_log(&RigParams::thesis(), 6.0, &common::refsim::default_taps(6.0), 1);
    let nominal = Profile::report_rig();
    let mut no_coulomb = nominal.clone();
    no_coulomb.set_on(env_core::EffectId::Coulomb, false);
    let sigmas = [0.000327 / 12f64.sqrt(), 0.0005];
    let mut bounds: Vec<(usize, usize)> = (0..log.len() - 80).step_by(40).map(|s| (s, s + 40)).collect();
    bounds.push((log.len() - 80, log.len() - 5));
    for (name, profile) in [("nominal", &nominal), ("without coulomb", &no_coulomb)] {
        let model = replay_model(profile).unwrap();
        let jobs: Vec<SegmentJob> = bounds
            .iter()
            .map(|&(start, end)| {
                let a = Anchor::at_sample(&model, &log, start, sigmas, log.period_s());
                SegmentJob { start, end, s0: a.at, anchor: Some(a) }
            })
            .collect();
        let bits = |v: &[f64]| v.iter().map(|e| e.to_bits()).collect::<Vec<_>>();
        for size in [4, 3] {
            let grouped: Vec<_> = jobs.chunks(size).flat_map(|g| refine_group(&model, &log, g, 8, sigmas)).collect();
            assert_eq!(grouped.len(), jobs.len());
            let mut moved = 0;
            for (job, g) in jobs.iter().zip(&grouped) {
                let one = refine_segment(&model, &log, job.start, job.end, job.s0, 8, sigmas, job.anchor.as_ref());
                let at = format!("{name}, groups of {size}, segment at {}", job.start);
                assert_eq!(bits(&g.start), bits(&one.start), "{at}: start");
                assert_eq!(bits(&g.x_m), bits(&one.x_m), "{at}: x");
                assert_eq!(bits(&g.theta_rad), bits(&one.theta_rad), "{at}: theta");
                moved += usize::from(g.start != job.s0);
            }
            // The fits did something: most starts left their anchors.
            assert!(moved * 2 > jobs.len(), "{name}: only {moved} of {} starts moved", jobs.len());
        }
    }
}
