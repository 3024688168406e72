//! One effect hidden in measured-like data (noise and quantization on):
//! the workflow names exactly it, recovers its main parameter within 15 %
//! and at least halves the gap.

mod common;

use common::*;
use env_core::{Actuation, EffectId};

#[test]
fn coulomb() {
    let nom = nominal(Actuation::Current, &[EffectId::Coulomb]);
    let d = run(&nom, &["coulomb=coulomb_n=5.29"], &open_loop(Actuation::Current));
    assert_single(&d, EffectId::Coulomb, 5.29);
}

#[test]
fn stiction() {
    let nom = nominal(Actuation::Current, &[EffectId::Stiction]);
    let d = run(&nom, &["stiction=breakaway_n=8.0"], &open_loop(Actuation::Current));
    assert_single(&d, EffectId::Stiction, 8.0);
}

#[test]
fn viscous() {
    let nom = nominal(Actuation::Current, &[EffectId::Viscous]);
    let d = run(&nom, &["viscous=rail_viscous_n_s_per_m=5.1343"], &open_loop(Actuation::Current));
    assert_single(&d, EffectId::Viscous, 5.1343);
}

#[test]
fn dead_zone() {
    let nom = nominal(Actuation::Current, &[EffectId::DeadZone]);
    let d = run(&nom, &["dead_zone=dead_zone_current_a=1.0"], &open_loop(Actuation::Current));
    assert_single(&d, EffectId::DeadZone, 1.0);
}

#[test]
fn saturation() {
    // Commands up to 7.5 A against a 5 A limit: the limit must be hit to be seen.
    let nom = nominal(Actuation::Current, &[EffectId::Saturation]);
    let mut spec = open_loop(Actuation::Current);
    spec.amplitude = 6.0;
    let d = run(&nom, &["saturation=max_current_a=5.0"], &spec);
    assert_single(&d, EffectId::Saturation, 5.0);
}

#[test]
fn delay() {
    let nom = nominal(Actuation::Current, &[EffectId::Delay]);
    let d = run(&nom, &["delay=command_delay_samples=2"], &open_loop(Actuation::Current));
    assert_single(&d, EffectId::Delay, 2.0);
}

#[test]
fn pivot_damping() {
    // The hanging pendulum starts swinging: the damping shows in the angle channel.
    let nom = nominal(Actuation::Current, &[EffectId::PivotDamping]);
    let mut spec = open_loop(Actuation::Current);
    spec.theta0_rad = std::f64::consts::PI - 0.3;
    let d = run(&nom, &["pivot_damping=pivot_damping_n_m_s_per_rad=0.005"], &spec);
    assert_single(&d, EffectId::PivotDamping, 0.005);
}

#[test]
fn angle_offset() {
    // The hanging pendulum's angle channel reads 0.02 rad off its rest position.
    let nom = nominal(Actuation::Current, &[EffectId::AngleOffset]);
    let d = run(&nom, &["angle_offset=angle_offset_rad=0.02"], &open_loop(Actuation::Current));
    assert_single(&d, EffectId::AngleOffset, 0.02);
}

#[test]
fn back_emf() {
    // Back-EMF exists only in voltage mode.
    let nom = nominal(Actuation::Voltage, &[EffectId::BackEmf]);
    let d = run(&nom, &["back_emf=back_emf_v_s_per_rad=0.0592"], &open_loop(Actuation::Voltage));
    assert_single(&d, EffectId::BackEmf, 0.0592);
}
