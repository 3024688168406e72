//! The parallel batch: determinism, seeding, randomization.

use env_core::{Batch, Profile, Scenario, InitialState};

fn randomized_profile() -> Profile {
    let mut p = Profile::report_rig();
    p.set_randomize("rig.cart_mass_kg", 1.2, 1.4).unwrap();
    p.set_randomize("effects.coulomb.coulomb_n", 3.0, 5.0).unwrap();
    p
}

fn scenario() -> Scenario {
    Scenario { initial: InitialState { low: [-0.1, 0.0, -0.2, -0.1], high: [0.1, 0.0, 0.2, 0.1] }, kicks: vec![] }
}

fn run(threads: usize) -> Vec<[f64; 4]> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut b = Batch::new(randomized_profile(), scenario(), 300, 42).unwrap();
        let mut out = Vec::new();
        for k in 0..200 {
            let u: Vec<f64> = (0..b.len()).map(|i| ((i + k) % 7) as f64 - 3.0).collect();
            b.step(&u).unwrap();
            if k == 100 {
                b.reset_env(5, None).unwrap();
            }
        }
        for i in 0..b.len() {
            out.push(b.state(i).to_array());
            out.push(b.observation(i));
        }
        out
    })
}

#[test]
fn same_seed_same_batch_whatever_the_thread_count() {
    assert_eq!(run(1), run(2));
}

#[test]
fn env_i_of_a_batch_equals_a_single_env_seeded_seed_plus_i() {
    let mut big = Batch::new(randomized_profile(), scenario(), 8, 100).unwrap();
    let mut single = Batch::new(randomized_profile(), scenario(), 1, 103).unwrap();
    for _ in 0..50 {
        big.step(&[1.0; 8]).unwrap();
        single.step(&[1.0]).unwrap();
    }
    assert_eq!(big.state(3), single.state(0));
    assert_eq!(big.observation(3), single.observation(0));
    assert_ne!(big.state(2), single.state(0));
}

#[test]
fn randomization_draws_within_range_and_reproducibly() {
    let b1 = Batch::new(randomized_profile(), scenario(), 50, 7).unwrap();
    let b2 = Batch::new(randomized_profile(), scenario(), 50, 7).unwrap();
    let masses: Vec<f64> = (0..50).map(|i| b1.slot(i).model.body.mass_x_kg).collect();
    let m2: Vec<f64> = (0..50).map(|i| b2.slot(i).model.body.mass_x_kg).collect();
    assert_eq!(masses, m2);
    let gamma = 3.5e-5 / (0.026f64 * 0.026);
    assert!(masses.iter().all(|m| *m >= 1.2 + 0.277 + gamma - 1e-12 && *m <= 1.4 + 0.277 + gamma + 1e-12));
    let spread = masses.iter().cloned().fold(f64::MIN, f64::max) - masses.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.1, "draws spread {spread}");
}

#[test]
fn bad_commands_are_errors_not_nans() {
    let mut b = Batch::new(Profile::report_rig(), Scenario::default(), 2, 0).unwrap();
    assert!(b.step(&[0.0]).is_err());
    let e = b.step(&[0.0, f64::NAN]).unwrap_err();
    assert!(e.to_string().contains("action[1]"), "{e}");
    assert!(b.observations().iter().all(|o| o.iter().all(|v| v.is_finite())));
}
