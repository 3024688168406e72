//! The report's own measurements through the same fitting loop: the dead
//! zone in Table 2, Coulomb plus viscous friction in Table 5.

use env_core::EffectId;
use sysid::gap;
use sysid::{identify, Calibration, Options};
use sysid::{BlockedCart, SteadySpeed};

#[test]
fn table2_finds_the_dead_zone() {
    let exp = BlockedCart::table2();
    let nominal = BlockedCart::nominal();
    // With the torque constant at Table 1's value (k_T / r_m = 2.277 N/A).
    let fixed = identify(&exp, &nominal, 12.0, &Options::default());
    let names: Vec<&str> = fixed.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec!["dead_zone"]);
    let dz_fixed = fixed.profile.value(EffectId::DeadZone, "dead_zone_current_a");
    // With the torque constant refitted too: the report's straight line.
    let opts = Options {
        calibrate: vec![Calibration { path: "rig.torque_constant_n_m_per_a".into(), low: 0.03, high: 0.09 }],
        ..Options::default()
    };
    let free = identify(&exp, &nominal, 12.0, &opts);
    let names: Vec<&str> = free.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec!["dead_zone"]);
    let dz = free.profile.value(EffectId::DeadZone, "dead_zone_current_a");
    let slope_a_per_n = free.profile.rig("pulley_radius_m") / free.profile.rig("torque_constant_n_m_per_a");
    eprintln!("Table 2: dead zone {dz_fixed:.3} A (k_T fixed); refit: I = {slope_a_per_n:.4} F + {dz:.4}  (report: I = 0.482 F + 2.51)");
    eprintln!("gap {:?} -> {:?}", gap(&exp, &nominal), gap(&exp, &free.profile));
    assert!((dz - 2.51).abs() < 0.15 * 2.51, "dead zone {dz}");
    assert!((slope_a_per_n - 0.482).abs() < 0.05 * 0.482, "slope {slope_a_per_n}");
    assert!((dz_fixed - 2.51).abs() < 0.25 * 2.51, "dead zone with k_T fixed {dz_fixed}");
}

#[test]
fn table5_finds_coulomb_and_viscous() {
    let exp = SteadySpeed::table5();
    let nominal = SteadySpeed::nominal();
    let out = identify(&exp, &nominal, 10.0, &Options::default());
    let mut names: Vec<&str> = out.named.iter().map(|e| e.name.as_str()).collect();
    names.sort();
    assert_eq!(names, vec!["coulomb", "viscous"]);
    let mu_c = out.profile.value(EffectId::Coulomb, "coulomb_n") / SteadySpeed::normal_force_n(&out.profile);
    let eps = out.profile.value(EffectId::Viscous, "rail_viscous_n_s_per_m");
    eprintln!("Table 5: mu_c = {mu_c:.4}, eps = {eps:.4}  (report LS: 0.7318, 4.4595; 2-row solve: 0.7230, 5.1343)");
    assert!((mu_c - 0.7318).abs() < 0.01, "mu_c {mu_c}");
    assert!((eps - 4.4595).abs() < 0.1, "eps {eps}");
}
