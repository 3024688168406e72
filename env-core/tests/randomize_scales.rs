//! Scale groups (`[randomize.scale.NAME]`): one factor per episode on several
//! parameters, so that jointly varying quantities keep their order.

use env_core::randomize::sample_model;
use env_core::Profile;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

const FRICTION: [&str; 3] = ["effects.viscous.rail_viscous_n_s_per_m", "effects.coulomb.coulomb_n", "effects.stiction.breakaway_n"];

fn friction_paths() -> Vec<String> {
    FRICTION.iter().map(|s| s.to_string()).collect()
}

fn err(toml: &str) -> env_core::ConfigError {
    Profile::from_toml_str(toml).expect_err("profile should be rejected")
}

#[test]
fn one_factor_scales_every_path_and_keeps_breakaway_above_coulomb() {
    let mut p = Profile::report_rig();
    p.set_randomize_scale("rail_friction", 0.7, 1.6, &friction_paths()).unwrap();
    let nominal = env_core::Model::from_profile(&p).unwrap().friction;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for _ in 0..400 {
        let f = sample_model(&p, &mut rng).unwrap().friction;
        let k = f.coulomb_n / nominal.coulomb_n;
        // The same factor on all three, so their ratios are the profile's.
        assert!((f.breakaway_n / nominal.breakaway_n - k).abs() < 1e-12, "breakaway drawn apart from coulomb");
        assert!((f.viscous_n_s_per_m / nominal.viscous_n_s_per_m - k).abs() < 1e-12, "viscous drawn apart from coulomb");
        assert!(f.breakaway_n >= f.coulomb_n);
        assert!((0.7..1.6).contains(&k), "factor {k} outside [0.7, 1.6)");
        (lo, hi) = (lo.min(k), hi.max(k));
    }
    // Uniform over the range: 400 draws reach within 2 % of both ends.
    assert!(lo < 0.72 && hi > 1.58, "draws spanned only [{lo}, {hi}]");
}

#[test]
fn profiles_without_groups_draw_as_before_groups_existed() {
    // Ranges are drawn first, so adding a group leaves their draws alone.
    let mut plain = Profile::report_rig();
    plain.set_randomize("rig.cart_mass_kg", 1.2, 1.4).unwrap();
    let mut grouped = plain.clone();
    grouped.set_randomize_scale("rail_friction", 0.7, 1.6, &friction_paths()).unwrap();
    let (mut a, mut b) = (Xoshiro256PlusPlus::seed_from_u64(9), Xoshiro256PlusPlus::seed_from_u64(9));
    for _ in 0..20 {
        let (ma, mb) = (sample_model(&plain, &mut a).unwrap(), sample_model(&grouped, &mut b).unwrap());
        assert_eq!(format!("{:?}", ma.body), format!("{:?}", mb.body));
        // Re-align the streams: the grouped profile drew one factor more.
        let _: f64 = rand::RngExt::random_range(&mut a, 0.0..1.0);
    }
}

#[test]
fn toml_round_trip_keeps_the_groups() {
    let mut p = Profile::report_rig();
    p.set_randomize("rig.cart_mass_kg", 1.2, 1.4).unwrap();
    p.set_randomize_scale("rail_friction", 0.7, 1.6, &friction_paths()).unwrap();
    let text = p.to_toml_string();
    assert!(text.contains("[randomize.scale.rail_friction]"), "{text}");
    assert_eq!(Profile::from_toml_str(&text).unwrap(), p);
}

#[test]
fn bad_groups_are_named_with_their_field() {
    let head = "[randomize.scale.rail_friction]\n";
    let paths = "paths = [\"effects.coulomb.coulomb_n\"]\n";
    for (body, field, says) in [
        (format!("factor = [nan, 1.5]\n{paths}"), "randomize.scale.rail_friction.factor", "(0, 10]"),
        (format!("factor = [0.7, inf]\n{paths}"), "randomize.scale.rail_friction.factor", "(0, 10]"),
        (format!("factor = [0.0, 1.5]\n{paths}"), "randomize.scale.rail_friction.factor", "(0, 10]"),
        (format!("factor = [1.5, 0.7]\n{paths}"), "randomize.scale.rail_friction.factor", "must not exceed"),
        (format!("factor = [0.7]\n{paths}"), "randomize.scale.rail_friction.factor", "pair"),
        ("factor = [0.7, 1.5]\npaths = []\n".into(), "randomize.scale.rail_friction.paths", "at least one"),
        ("factor = [0.7, 1.5]\n".into(), "randomize.scale.rail_friction.paths", "list"),
        (format!("factor = [0.7, 1.5]\n{paths}gain = 2\n"), "randomize.scale.rail_friction.gain", "allowed: factor, paths"),
        (
            "factor = [0.7, 1.5]\npaths = [\"effects.delay.command_delay_samples\"]\n".into(),
            "randomize.scale.rail_friction.paths[\"effects.delay.command_delay_samples\"]",
            "whole count",
        ),
        (
            "factor = [0.7, 1.5]\npaths = [\"effects.coulomb.friction\"]\n".into(),
            "randomize.scale.rail_friction.paths[\"effects.coulomb.friction\"]",
            "",
        ),
    ] {
        let e = err(&format!("{head}{body}"));
        assert_eq!(e.field, field, "{body}: {e}");
        assert!(e.message.contains(says), "{body}: {e}");
    }
}

#[test]
fn a_path_is_randomized_once() {
    let mut p = Profile::report_rig();
    p.set_randomize("effects.coulomb.coulomb_n", 4.0, 5.0).unwrap();
    let e = p.set_randomize_scale("rail_friction", 0.7, 1.6, &friction_paths()).unwrap_err();
    assert!(e.message.contains("own [randomize] range"), "{e}");
    let mut q = Profile::report_rig();
    q.set_randomize_scale("rail_friction", 0.7, 1.6, &friction_paths()).unwrap();
    let e = q.set_randomize("effects.coulomb.coulomb_n", 4.0, 5.0).unwrap_err();
    assert!(e.message.contains("rail_friction"), "{e}");
    let e = q.set_randomize_scale("other", 0.9, 1.1, &["effects.coulomb.coulomb_n".to_string()]).unwrap_err();
    assert!(e.message.contains("rail_friction"), "{e}");
}

#[test]
fn a_factor_that_would_leave_a_spec_range_is_refused() {
    // The angle noise's spec allows at most 1 rad: 0.2 rad x 6 leaves it.
    let mut p = Profile::report_rig();
    p.set("effects.sensor_noise.noise_theta_rad", 0.2).unwrap();
    let path = vec!["effects.sensor_noise.noise_theta_rad".to_string()];
    let e = p.set_randomize_scale("noise", 0.5, 6.0, &path).unwrap_err();
    assert!(e.field.starts_with("randomize.scale.noise.paths"), "{e}");
    assert!(e.field.contains("x 6"), "the field names the factor end: {e}");
    p.set_randomize_scale("noise", 0.5, 4.0, &path).unwrap();
    assert!(p.is_randomized());
}
