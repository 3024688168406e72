//! `Batch::step_where`: inactive environments are left exactly as they were.

use env_core::{Batch, Profile, Scenario};

#[test]
fn inactive_envs_are_untouched_and_active_ones_match_step() {
    let p = Profile::report_rig();
    let mut a = Batch::new(p.clone(), Scenario::default(), 100, 7).unwrap();
    let mut b = Batch::new(p, Scenario::default(), 100, 7).unwrap();
    let u: Vec<f64> = (0..100).map(|i| (i as f64 - 50.0) * 0.1).collect();
    let active: Vec<bool> = (0..100).map(|i| i % 3 != 0).collect();
    let before: Vec<_> = (0..100).map(|i| (a.state(i).to_array(), a.observation(i), a.slot(i).steps)).collect();
    a.step_where(&u, &active).unwrap();
    b.step(&u).unwrap();
    for i in 0..100 {
        if active[i] {
            assert_eq!(a.state(i).to_array(), b.state(i).to_array());
            assert_eq!(a.observation(i), b.observation(i));
        } else {
            assert_eq!((a.state(i).to_array(), a.observation(i), a.slot(i).steps), before[i]);
        }
    }
    // A NaN command of an inactive environment is ignored; of an active one, rejected.
    let mut u2 = u.clone();
    u2[0] = f64::NAN;
    a.step_where(&u2, &active).unwrap();
    u2[1] = f64::NAN;
    assert!(a.step_where(&u2, &active).is_err());
    assert!(a.step_where(&u, &active[..5]).is_err());
}
