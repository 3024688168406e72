//! The report's Table 7 gains from our discrete LQR design.

use baselines::controllers::ReportCase;
use baselines::lqr::{closed_loop, dlqr};
use env_core::linear::{eigenvalues, report_force_model, report_voltage_model, zoh};
use env_core::{Actuation, Profile};

fn design(case: ReportCase) -> [f64; 4] {
    let p = Profile::report_rig();
    let c = match case.actuation() {
        Actuation::Voltage => report_voltage_model(&p, 5.13),
        _ => report_force_model(&p, 5.13),
    };
    dlqr(&zoh(&c, 0.005), case.q_diag(), 1.0).expect("converges")
}

/// Table 7 prints K[0] of the filtered current case as -19.4070; the design
/// (here, and by SDA and by Riccati iteration alike) gives -19.40726, i.e.
/// -19.4073. The other 15 entries agree to all 4 printed decimals, and no
/// variant of g or b reproduces -19.4070 without breaking them, so we take it
/// as a slip in the last printed digit and allow 3e-4 on that one entry.
const KNOWN_SLIP: (ReportCase, usize, f64) = (ReportCase::CurrentFiltered, 0, 3e-4);

#[test]
fn all_four_table7_gains_to_4_decimals() {
    for case in ReportCase::ALL {
        let k = design(case);
        let want = case.table7_gain();
        for i in 0..4 {
            let tol = if (case, i) == (KNOWN_SLIP.0, KNOWN_SLIP.1) { KNOWN_SLIP.2 } else { 5e-5 };
            assert!((k[i] - want[i]).abs() < tol, "{}: K = {k:?}, Table 7 {want:?}", case.name());
        }
    }
}

#[test]
fn closed_loop_is_stable_inside_the_unit_circle() {
    let p = Profile::report_rig();
    let d = zoh(&report_force_model(&p, 5.13), 0.005);
    let k = design(ReportCase::CurrentDeadZone);
    for ev in eigenvalues(&closed_loop(&d, &k)) {
        assert!(ev.norm() < 1.0, "closed-loop eigenvalue {ev}");
    }
}

/// Issue 34: `cartpend lqr --q 1e300,1,1,1` printed a gain whose closed loop has an
/// eigenvalue of 1.02 (unstable) and exited 0. A design that does not stabilize is none.
#[test]
fn weights_too_far_apart_give_no_design_instead_of_an_unstable_gain() {
    let p = Profile::report_rig();
    for q in [[1e300, 1.0, 1.0, 1.0], [1.0, 1.0, 1e300, 1.0]] {
        assert!(baselines::lqr::design(&p, Actuation::Current, q, 1.0).is_none(), "q = {q:?}");
    }
    // Every design that is given stabilizes: strictly inside the unit circle.
    for q in [[55.0, 1.0, 580.0, 1.0], [1e8, 1.0, 1e8, 1.0], [1.0, 1.0, 1.0, 1.0]] {
        let d = baselines::lqr::design(&p, Actuation::Current, q, 1.0).expect("a stabilizing design");
        assert!(d.closed_loop_discrete.iter().all(|e| e.re.hypot(e.im) < 1.0), "q = {q:?}: {:?}", d.closed_loop_discrete);
    }
}
