//! Critical recovery angles (report 4.2.3) and the sweep.

use baselines::controllers::{Controller, ReportCase};
use baselines::recovery::critical_angle;
use baselines::sweep;
use env_core::{Actuation, EffectId, Profile, Scenario};

/// The report's Simulink set-up of 4.2.3: the rigid body with its viscous
/// friction b = 5.13, the dead zone and the amplifier saturation.
fn report_simulation(actuation: Actuation) -> Profile {
    let id = Profile::builtin("report-identified").unwrap();
    let mut p = Profile::ideal(actuation);
    p.rig = id.rig.clone();
    p.effects = id.effects.clone();
    for e in EffectId::ALL {
        p.set_on(*e, matches!(e, EffectId::Viscous | EffectId::DeadZone | EffectId::Saturation));
    }
    p.set("effects.viscous.rail_viscous_n_s_per_m", 5.13).unwrap();
    p
}

fn angle(p: &Profile, case: ReportCase) -> f64 {
    let make = move || Box::new(case.controller()) as Box<dyn Controller>;
    critical_angle(p, &make, 1.2, 0.005, 0)
}

#[test]
fn critical_recovery_beside_the_report() {
    let cur = angle(&report_simulation(Actuation::Current), ReportCase::CurrentDeadZone);
    let volt = angle(&report_simulation(Actuation::Voltage), ReportCase::VoltageFiltered);
    let mut rig = Profile::report_rig();
    let rig_cur = angle(&rig, ReportCase::CurrentDeadZone);
    rig.actuation = Actuation::Voltage;
    let rig_volt = angle(&rig, ReportCase::VoltageFiltered);
    println!("critical recovery, report's simulation set-up: current {cur:.3} rad (report 0.33), voltage {volt:.3} rad (report 0.37)");
    println!("critical recovery, report-rig profile:          current {rig_cur:.3} rad, voltage {rig_volt:.3} rad");
    // The report's own set-up reproduces its figures to within 0.03 rad.
    assert!((cur - 0.33).abs() < 0.03, "current {cur}");
    assert!((volt - 0.37).abs() < 0.03, "voltage {volt}");
    // On the default profile both recover from the report's 0.2 rad start.
    assert!(rig_cur > 0.2 && rig_volt > 0.2, "report-rig {rig_cur} {rig_volt}");
}

#[test]
fn sweep_builds_ablation_variants_from_the_catalog() {
    let base = Profile::report_rig();
    let v = sweep::variants(&base).unwrap();
    let names: Vec<&str> = v.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names[0], "full");
    for e in base.effects_on() {
        assert!(names.contains(&format!("no-{e}").as_str()), "missing ablation of {e}");
    }
    assert!(names.contains(&"ideal") && names.contains(&"report-identified"));
    // Issue 11: report-rig's dead zone is 0 A in current mode, so its
    // ablation there repeated the full row (in voltage mode it is 0.87 V);
    // back-EMF is inside the current loop's bandwidth, so also a no-op there.
    let noops = |act| -> Vec<String> {
        v.iter().filter(|x| sweep::is_noop(x, &base, act)).map(|x| x.name.clone()).collect()
    };
    assert_eq!(noops(Actuation::Current), vec!["no-dead_zone".to_string(), "no-back_emf".to_string()]);
    assert!(noops(Actuation::Voltage).is_empty(), "{:?}", noops(Actuation::Voltage));
    let current: Vec<String> = sweep::variants_for(&base, Actuation::Current).unwrap().into_iter().map(|v| v.name).collect();
    assert!(!current.contains(&"no-dead_zone".to_string()) && current.contains(&"no-coulomb".to_string()));
    let spec = sweep::SweepSpec {
        base,
        actuations: vec![Actuation::Current, Actuation::Voltage],
        controllers: vec![],
        variants: vec!["full".into(), "ideal".into()],
        seeds: vec![0],
        seconds: 10.0,
        scenario: Scenario::default(),
    };
    let rows = sweep::run(&spec).unwrap();
    assert_eq!(rows.len(), (4 + 2) * 2);
    for r in rows.iter().filter(|r| r.variant == "ideal") {
        assert!(r.figures.success, "{} failed on the ideal model", r.controller);
    }
}
