//! The start state is fitted, not read off the first samples: at hanging
//! rest the angle sits on the +-pi seam, and the gap of clean data must not
//! depend on the noise seed. Main data: the independent reference engine.

mod common;

use common::refsim::{mix_log, RigParams};
use env_core::Profile;
use sysid::gap;
use sysid::{ReplayMode, TimeSeries};
use sysid::{synthesize, truth_profile, Excitation, SynthSpec};

/// Free-run theta gaps (rad) of clean logs over seeds.
fn theta_gaps(logs: Vec<sysid::Log>, model: &Profile) -> Vec<f64> {
    logs.into_iter()
        .map(|log| {
            let exp = TimeSeries::new(log, ReplayMode::Free, model);
            let g = gap(&exp, model);
            eprintln!("gap x {:.6} m theta {:.6} rad total {:.5}", g.channel("x_m").unwrap().rms, g.channel("theta_rad").unwrap().rms, g.total());
            g.channel("theta_rad").unwrap().rms
        })
        .collect()
}

fn spread(g: &[f64]) -> f64 {
    let max = g.iter().cloned().fold(0.0, f64::max);
    let min = g.iter().cloned().fold(f64::INFINITY, f64::min);
    max / min
}

#[test]
fn clean_engine_logs_give_a_gap_that_does_not_depend_on_the_seed() {
    let p = RigParams::thesis();
    let model = Profile::report_rig();
    let g = theta_gaps((1..=6).map(|seed| mix_log(&p, 20.0, seed)).collect(), &model);
    assert!(spread(&g) < 3.0, "theta gaps vary {:.1}x over seeds: {g:?}", spread(&g));
    // Within a few times the 0.5 mrad angle noise.
    assert!(g.iter().all(|x| *x < 0.005), "{g:?}");
}

#[test]
fn clean_synth_logs_give_a_gap_that_does_not_depend_on_the_seed() {
    let truth = truth_profile(&Profile::report_rig(), &[]).unwrap();
    let logs = (1..=6)
        .map(|seed| {
            let mut spec = SynthSpec::open_loop(Excitation::Mix, 20.0, truth.actuation);
            spec.seed = seed;
            synthesize(&truth, &spec).unwrap()
        })
        .collect();
    let g = theta_gaps(logs, &truth);
    assert!(spread(&g) < 3.0, "theta gaps vary {:.1}x over seeds: {g:?}", spread(&g));
    assert!(g.iter().all(|x| *x < 0.003), "{g:?}");
}
