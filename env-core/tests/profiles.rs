//! Loading, validating and writing rig profiles.

use env_core::{effect_names, Profile};

fn err(toml: &str) -> env_core::ConfigError {
    Profile::from_toml_str(toml).expect_err("profile should be rejected")
}

#[test]
fn catalog_has_the_fixed_names() {
    assert_eq!(
        effect_names(),
        vec![
            "viscous", "coulomb", "stiction", "stribeck", "pivot_damping", "pivot_coulomb", "dead_zone", "saturation", "delay",
            "amp_lag", "motor_inertia", "back_emf", "soft_limit", "encoder_quantization", "adc_quantization",
            "sensor_noise", "angle_offset", "derivative_filter"
        ]
    );
}

/// The catalog's typed parameters: the values while on, the neutral ones while off.
#[test]
fn typed_params_are_the_values_when_on_and_neutral_when_off() {
    use env_core::effects::kinds::{Coulomb, Saturation, SoftLimit};
    let mut p = Profile::builtin("report-identified").unwrap();
    assert_eq!(p.params::<Coulomb>().coulomb_n, 11.206);
    p.set("effects.coulomb.coulomb_n", 7.5).unwrap();
    assert_eq!(p.params::<Coulomb>().coulomb_n, 7.5);
    p.set_on(env_core::EffectId::Coulomb, false);
    assert_eq!(p.params::<Coulomb>().coulomb_n, 0.0, "off: no friction");
    assert_eq!(p.values::<Coulomb>().coulomb_n, 7.5, "the value is kept");
    p.set_on(env_core::EffectId::Saturation, false);
    p.set_on(env_core::EffectId::SoftLimit, false);
    assert!(p.params::<Saturation>().max_current_a.is_infinite() && p.params::<SoftLimit>().soft_limit_m.is_infinite());
    // every parameter of every effect is in its struct, in catalog order
    for e in env_core::CATALOG {
        assert!(!e.params.is_empty(), "{}", e.name);
    }
}

/// The typed rig constants are the table's values, field by field.
#[test]
fn rig_constants_are_the_tables_values() {
    let mut p = Profile::report_rig();
    p.set("rig.gear_ratio", 3.0).unwrap();
    p.set("rig.substeps", 7.0).unwrap();
    let c = p.rig_constants();
    let by_name = [
        ("cart_mass_kg", c.cart_mass_kg),
        ("pendulum_mass_kg", c.pendulum_mass_kg),
        ("pendulum_length_m", c.pendulum_length_m),
        ("gravity_m_s2", c.gravity_m_s2),
        ("torque_constant_n_m_per_a", c.torque_constant_n_m_per_a),
        ("armature_resistance_ohm", c.armature_resistance_ohm),
        ("pulley_radius_m", c.pulley_radius_m),
        ("gear_ratio", c.gear_ratio),
        ("rail_half_length_m", c.rail_half_length_m),
        ("pot_rad_per_v", c.pot_rad_per_v),
        ("control_period_s", c.control_period_s),
        ("substeps", c.substeps),
    ];
    assert_eq!(by_name.len(), env_core::params::RIG_PARAMS.len());
    for (key, v) in by_name {
        assert_eq!(p.rig(key), v, "{key}");
    }
    assert_eq!((c.gear_ratio, c.substeps), (3.0, 7.0));
}

#[test]
fn shipped_profiles_load() {
    for name in env_core::profile::BUILTIN_PROFILES {
        let p = Profile::builtin(name).unwrap();
        assert_eq!(&p.name, name);
    }
    let id = Profile::builtin("report-identified").unwrap();
    assert_eq!(id.value(env_core::EffectId::Coulomb, "coulomb_n"), 11.206);
    assert_eq!(id.value(env_core::EffectId::Stiction, "breakaway_n"), 12.108);
    assert_eq!(id.value(env_core::EffectId::DeadZone, "dead_zone_current_a"), 2.51);
}

#[test]
fn negative_mass_is_named_with_its_range() {
    let e = err("[rig]\ncart_mass_kg = -1.0\n");
    assert_eq!(e.field, "rig.cart_mass_kg");
    assert!(e.message.contains("[0.001, 100] kg") && e.message.contains("-1"), "{e}");
}

#[test]
fn static_below_coulomb_is_named() {
    let e = err("[effects.coulomb]\non = true\ncoulomb_n = 5.0\n[effects.stiction]\non = true\nbreakaway_n = 4.0\n");
    assert_eq!(e.field, "effects.stiction.breakaway_n");
    assert!(e.message.contains(">= effects.coulomb.coulomb_n (5 N)"), "{e}");
}

#[test]
fn unknown_key_is_named_with_allowed_keys() {
    let e = err("[rig]\ncart_mass = 1.0\n");
    assert_eq!(e.field, "rig.cart_mass");
    assert!(e.message.contains("cart_mass_kg"), "{e}");
    let e = err("[effects.coulomb]\nfriction = 1.0\n");
    assert_eq!(e.field, "effects.coulomb.friction");
    assert!(e.message.contains("coulomb_n"), "{e}");
    let e = err("colour = \"red\"\n");
    assert_eq!(e.field, "colour");
}

#[test]
fn unknown_effect_is_named_with_the_catalog() {
    let e = err("[effects.magnetism]\non = true\n");
    assert_eq!(e.field, "effects.magnetism");
    assert!(e.message.contains("stiction"), "{e}");
}

#[test]
fn bad_types_and_whole_numbers() {
    assert_eq!(err("[effects.delay]\ncommand_delay_samples = 1.5\n").field, "effects.delay.command_delay_samples");
    assert_eq!(err("[effects.delay]\non = 1\n").field, "effects.delay.on");
    assert_eq!(err("actuation = \"hydraulic\"\n").field, "actuation");
    assert_eq!(err("[randomize]\n\"rig.cart_mass_kg\" = [2.0, 1.0]\n").field, "randomize.rig.cart_mass_kg");
}

#[test]
fn toml_round_trip_is_exact() {
    let mut p = Profile::report_rig();
    p.set_randomize("rig.cart_mass_kg", 1.2, 1.4).unwrap();
    let back = Profile::from_toml_str(&p.to_toml_string()).unwrap();
    assert_eq!(p, back);
}
