//! Balancing logs of the independent reference engine (closed loop, the
//! report's controller, taps off any segment grid): one effect hidden from
//! the nominal model is named, its main parameter recovered within 15 %,
//! and the gap's excess over the clean log's gap at least halved.

mod common;

use common::refsim::{balance_log, default_taps, RigParams};
use common::*;
use env_core::{Actuation, EffectId};
use sysid::Experiment;
use sysid::ReplayMode;
use sysid::Diagnosis;

const SECONDS: f64 = 20.0;

/// The gap of a clean balancing log with the full nominal model: the floor
/// a correct model reaches, the same for every test here.
fn clean_gap() -> f64 {
    static GAP: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *GAP.get_or_init(|| {
        let log = balance_log(&RigParams::thesis(), SECONDS, &default_taps(SECONDS), 1);
        let nominal = nominal(Actuation::Current, &[]);
        let mode = ReplayMode::Shooting { horizon: sysid::DEFAULT_HORIZON_SAMPLES };
        let exp = sysid::TimeSeries::new(log, mode, &nominal);
        sysid::gap(&exp, &nominal).total()
    })
}

fn assert_found(d: &Diagnosis, id: EffectId, truth: f64, floor: f64) {
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(names, vec![id.name()], "named {names:?}");
    let v = fitted(d, id);
    let (before, after) = (d.gap_before.total(), d.gap_after.total());
    eprintln!("RESULT {}: fitted {v:.5}, truth {truth}, gap {before:.4} -> {after:.4}, clean floor {floor:.4}", id.name());
    assert!((v - truth).abs() <= 0.15 * truth.abs(), "{} fitted {v}, truth {truth}", id.name());
    assert!(after - floor <= 0.5 * (before - floor), "gap {before} -> {after} against the floor {floor}");
}

/// Issue 12: no false positive over 20 noise seeds of clean balancing logs
/// (the closed-loop form of `refit.rs`'s 20 clean open-loop logs), and the
/// true model's angle gap at the noise on each.
#[test]
fn clean_balancing_logs_name_nothing() {
    let mut best_wrong = (0.0f64, String::new());
    for seed in 1..=20 {
        let d = diagnose_balancing(&RigParams::thesis(), &[], SECONDS, seed);
        assert!(d.outcome.named.is_empty(), "seed {seed}: named {:?}", d.outcome.named);
        assert!(d.outcome.seen_not_named.is_empty(), "seed {seed}: seen {:?}", d.outcome.seen_not_named);
        let noise = d.experiment.floors()[1];
        let theta = d.gap_before.channel("theta_rad").unwrap().rms;
        // The offset is not named, and the report's estimate of it stays
        // inside the size the log resolves from.
        let b = d.outcome.below_resolution.iter().find(|b| b.effect == "angle_offset").expect("the offset is reported");
        assert!(b.resolves_from.is_some_and(|r| b.estimate.abs() < r), "seed {seed}: {b:?}");
        assert!(theta < 1.5 * noise, "seed {seed}: the true model's angle gap {theta:.2e} is not at the noise {noise:.2e}");
        for c in d.outcome.rounds.iter().flat_map(|r| &r.candidates) {
            if c.gain > best_wrong.0 {
                best_wrong = (c.gain, format!("{} = {:.5} (seed {seed})", c.name, c.value));
            }
        }
    }
    eprintln!("RESULT clean: best wrong candidate's held-out gain {:.2} %: {}", 100.0 * best_wrong.0, best_wrong.1);
}

#[test]
fn angle_offset() {
    let truth = RigParams { angle_offset_rad: 0.02, ..RigParams::thesis() };
    let d = diagnose_balancing(&truth, &[EffectId::AngleOffset], SECONDS, 1);
    assert_found(&d, EffectId::AngleOffset, 0.02, clean_gap());
}

/// Issue 36, item 1: a small angle offset in a balancing log, 0.012 rad
/// either sign (missed silently before: it sits between the coarse grid's
/// 0 and 0.025 rad, both costing about the nominal's own value, so the
/// screen saw no gain and never refined), seeds 1-2: named within 15 %,
/// nothing else.
#[test]
fn small_angle_offsets_are_named() {
    for (truth_rad, seed) in [(0.012, 1), (-0.012, 2)] {
        let truth = RigParams { angle_offset_rad: truth_rad, ..RigParams::thesis() };
        let d = diagnose_balancing(&truth, &[EffectId::AngleOffset], SECONDS, seed);
        let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(names, ["angle_offset"], "{truth_rad} rad, seed {seed}: unidentifiable {:?}", d.outcome.unidentifiable);
        let v = fitted(&d, EffectId::AngleOffset);
        eprintln!("RESULT small angle offset {truth_rad} rad, seed {seed}: fitted {v:.5}");
        assert!((v - truth_rad).abs() <= 0.15 * truth_rad.abs(), "{truth_rad} rad, seed {seed}: fitted {v}");
    }
}

/// Issue 36, item 1: an offset of a third of the 0.02 rad above, 0.0067
/// rad, either sign, seeds 1-3 (seed 2 was missed silently: not named, not
/// under "cannot identify"). Each is named within 15 %, or reported below
/// what the log resolves: not named, nothing else named, its estimate of
/// the truth's sign and the size it resolves from above the truth (the
/// report does not claim a resolution that would have named it).
#[test]
fn an_offset_of_a_third_of_that_is_named_or_reported_below_the_logs_resolution() {
    for (truth_rad, seed) in [(0.0067, 1), (-0.0067, 2), (0.0067, 3)] {
        let truth = RigParams { angle_offset_rad: truth_rad, ..RigParams::thesis() };
        let d = diagnose_balancing(&truth, &[EffectId::AngleOffset], SECONDS, seed);
        let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        let below = d.outcome.below_resolution.iter().find(|b| b.effect == "angle_offset");
        if names.is_empty() {
            let b = below.unwrap_or_else(|| panic!("{truth_rad} rad, seed {seed}: missed silently: {:?}", d.outcome.below_resolution));
            let from = b.resolves_from.expect("a balancing log resolves an angle offset of some size");
            eprintln!("RESULT offset {truth_rad} rad, seed {seed}: below resolution, estimate {:.5} (gain {:.2} %), resolves from {from:.5}", b.estimate, 100.0 * b.gain);
            assert!(b.estimate * truth_rad > 0.0 && from > truth_rad.abs(), "{truth_rad} rad, seed {seed}: {b:?}");
            if seed == 2 {
                assert_reported_below_resolution(&d, from);
            }
        } else {
            assert_eq!(names, ["angle_offset"], "{truth_rad} rad, seed {seed}");
            assert!(below.is_none(), "named and reported below resolution: {below:?}");
            let v = fitted(&d, EffectId::AngleOffset);
            eprintln!("RESULT offset {truth_rad} rad, seed {seed}: named, fitted {v:.5}");
            assert!((v - truth_rad).abs() <= 0.15 * truth_rad.abs(), "{truth_rad} rad, seed {seed}: fitted {v}");
        }
    }
}

/// `summary.json` and `report.md` carry the offset below the log's resolution.
fn assert_reported_below_resolution(d: &Diagnosis, from: f64) {
    let dir = std::env::temp_dir().join(format!("sysid-below-resolution-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    sysid::write_time_series(&dir, d, "balance.csv", "report-rig", 0.0).unwrap();
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let b = summary["below_resolution"].as_array().unwrap().iter().find(|b| b["effect"] == "angle_offset").cloned().unwrap_or_default();
    assert_eq!(b["resolves_from"].as_f64(), Some(from), "{summary}");
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("## Below what this log resolves") && md.contains(&format!("+-{from:.4} rad")), "{md}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn delay() {
    let truth = RigParams { command_delay_samples: 2, ..RigParams::thesis() };
    let d = diagnose_balancing(&truth, &[EffectId::Delay], SECONDS, 1);
    assert_found(&d, EffectId::Delay, 2.0, clean_gap());
}

#[test]
fn dead_zone() {
    let truth = RigParams { dead_zone_a: 0.5, ..RigParams::thesis() };
    let d = diagnose_balancing(&truth, &[EffectId::DeadZone], SECONDS, 1);
    assert_found(&d, EffectId::DeadZone, 0.5, clean_gap());
}

#[test]
fn coulomb() {
    // Coulomb hidden: the nominal model keeps the breakaway (stiction) only.
    let d = diagnose_balancing(&RigParams::thesis(), &[EffectId::Coulomb], SECONDS, 1);
    assert_found(&d, EffectId::Coulomb, 5.29, clean_gap());
}

#[test]
fn pivot_damping_a_balancing_log_cannot_identify_is_reported_with_its_experiment() {
    // 0.005 N m s/rad, ten times the catalog's value: balancing keeps the
    // pendulum so slow (theta_dot ~0.08 rad/s rms) that its torque moves
    // the angle far below the noise. Scanned on this log's kind with the
    // rest of the model true, the held-out gain at the true value is 0.00 %
    // (0.01 % in 3 of 4 seeds with taps of 0.6 rad/s), and it reaches 0.7 %
    // only at 0.08, 160x the catalog's value; the naming threshold is 3 %. The log cannot name it, and the
    // report must say so rather than "none significant", with the size
    // from which the log would show it: none in the search range, and at
    // least 4x the truth here. Balancing while the cart tracks a sine does
    // name it (`closed_loop_tracking.rs`).
    let truth = RigParams { pivot_damping_n_m_s_per_rad: 0.005, ..RigParams::thesis() };
    let d = diagnose_balancing(&truth, &[EffectId::PivotDamping, EffectId::Delay], SECONDS, 1);
    let u = d.outcome.unidentifiable.iter().find(|u| u.effect == "pivot_damping").expect("pivot_damping not reported as unidentifiable");
    eprintln!("RESULT pivot damping, taps only: change {:.4} %, shows from {:?} (search range's top {})", 100.0 * u.change, u.shows_from, u.search_high);
    assert!(u.change.abs() < 0.05 && u.experiment.contains("free swings") && u.experiment.contains("tracks a sine"), "{u:?}");
    assert!(u.shows_from.is_none_or(|v| v >= 4.0 * 0.005), "{u:?}");
    // Delay is missing from this nominal model too, and the true rig has a
    // one-sample delay: the log is sensitive to it, so it is named, not
    // reported as unidentifiable.
    assert!(d.outcome.unidentifiable.iter().all(|u| u.effect != "delay"), "{:?}", d.outcome.unidentifiable);
    assert!(d.outcome.named.iter().any(|e| e.name == "delay"), "named {:?}", d.outcome.named);
    let dir = std::env::temp_dir().join(format!("sysid-cannot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    sysid::write_time_series(&dir, &d, "refsim", "report-rig", 0.0).unwrap();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("## What this log cannot identify") && md.contains("| pivot_damping |") && md.contains("shows from"), "{md}");
    let json = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(json.contains("\"cannot_identify\""), "{json}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn rail_friction_fifty_percent_high_is_refitted_or_its_look_alike_reported() {
    // Every effect on in the model, the rig's rail friction 50 % above it.
    // In a balancing log the cart slides only while it is pushed, so more
    // Coulomb friction and a larger amplifier dead zone (which removes a
    // fixed force from every push) fit about equally well: the loop must
    // either refit Coulomb or report the pair as ambiguous with the
    // experiment that separates them. Either way the gap closes.
    let mut truth = RigParams::thesis();
    truth.coulomb_n *= 1.5;
    truth.breakaway_n *= 1.5;
    let d = diagnose_balancing(&truth, &[], SECONDS, 1);
    let (before, after, floor) = (d.gap_before.total(), d.gap_after.total(), clean_gap());
    eprintln!("RESULT friction +50 %: named {:?}, ambiguous {:?}, gap {before:.4} -> {after:.4}", d.outcome.named, d.outcome.ambiguous);
    assert!(after - floor <= 0.5 * (before - floor), "gap {before} -> {after} against the floor {floor}");
    let first = &d.outcome.named[0];
    if first.name == "coulomb" {
        let v = first.params["coulomb_n"];
        assert!(first.refit.is_some() && (v - truth.coulomb_n).abs() <= 0.15 * truth.coulomb_n, "{first:?}");
    } else {
        let pair = d.outcome.ambiguous.iter().find(|a| a.effects.contains(&"coulomb".to_string()) && a.effects.contains(&first.name));
        let pair = pair.unwrap_or_else(|| panic!("{} named, coulomb neither named nor reported ambiguous: {:?}", first.name, d.outcome.ambiguous));
        assert!(pair.experiment.contains("coast-down"), "{pair:?}");
    }
}

/// Every rail friction level 50 % high (Coulomb, breakaway and viscous, as
/// a wetter or dirtier rail would be), seeds 1 and 2. The drive force goes
/// first (a Coulomb refit or its look-alike dead zone, reported ambiguous);
/// then three candidates gain alike, fitted alone with the first held at its
/// value: the viscous refit (6.3 % held out on seed 2), a delay refit 1 -> 0
/// (6.5 %) and a pivot dry friction at its bound (9.8 %). Added with the first
/// refitted jointly, the viscous refit leaves 0.0116 and the others 0.0163
/// and 0.0144 (`select::CONTENDER_SHARE`): the viscous refit must be named,
/// within 15 %, and nothing else. On seed 2 the delay was named before.
#[test]
fn every_rail_friction_level_fifty_percent_high_is_refitted_not_stood_in_for() {
    let mut truth = RigParams::thesis();
    truth.coulomb_n *= 1.5;
    truth.breakaway_n *= 1.5;
    truth.rail_viscous_n_s_per_m *= 1.5;
    let mut true_model = nominal(Actuation::Current, &[]);
    true_model.set("effects.stiction.breakaway_n", truth.breakaway_n).unwrap();
    true_model.set("effects.coulomb.coulomb_n", truth.coulomb_n).unwrap();
    true_model.set("effects.viscous.rail_viscous_n_s_per_m", truth.rail_viscous_n_s_per_m).unwrap();
    for seed in [1, 2] {
        let d = diagnose_balancing(&truth, &[], SECONDS, seed);
        let floor = sysid::gap(&d.experiment, &true_model).total();
        let (before, after) = (d.gap_before.total(), d.gap_after.total());
        let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
        eprintln!("RESULT friction levels +50 %, seed {seed}: named {:?}, gap {before:.4} -> {after:.4}, true model {floor:.4}", d.outcome.named);
        assert_eq!(names.len(), 2, "seed {seed}: named {names:?}");
        let drive = &d.outcome.named[0];
        match drive.name.as_str() {
            "coulomb" => assert!((drive.params["coulomb_n"] - truth.coulomb_n).abs() <= 0.15 * truth.coulomb_n, "{drive:?}"),
            other => assert!(
                d.outcome.ambiguous.iter().any(|a| a.effects.contains(&"coulomb".to_string()) && a.effects.contains(&other.to_string())),
                "seed {seed}: {other} named for the drive force, not reported ambiguous with coulomb: {:?}",
                d.outcome.ambiguous
            ),
        }
        let viscous = &d.outcome.named[1];
        assert_eq!(viscous.name, "viscous", "seed {seed}: named {names:?}");
        let v = viscous.params["rail_viscous_n_s_per_m"];
        assert!(viscous.refit.is_some() && (v - truth.rail_viscous_n_s_per_m).abs() <= 0.15 * truth.rail_viscous_n_s_per_m, "seed {seed}: {viscous:?}");
        assert!(after <= 1.1 * floor, "seed {seed}: gap {before} -> {after}, the true model's {floor}");
    }
}

/// Exactly `id` named, as a refit, `key` within 15 % of `truth` (exactly,
/// for whole numbers), not on a bound, and the gap's excess over `floor`
/// at least halved (the closed-loop form of `common::assert_refit`, whose
/// rule, the gap halved, a balancing log's floor does not allow).
fn assert_refit_over_floor(d: &Diagnosis, id: EffectId, key: &str, truth: f64, floor: f64) {
    let names: Vec<&str> = d.outcome.named.iter().map(|e| e.name.as_str()).collect();
    let (before, after) = (d.gap_before.total(), d.gap_after.total());
    eprintln!("RESULT {} refit to {truth}: named {:?}, gap {before:.4} -> {after:.4}, floor {floor:.4}", id.name(), d.outcome.named);
    assert_eq!(names, vec![id.name()], "named {names:?}");
    let e = &d.outcome.named[0];
    assert!(e.refit.is_some() && e.at_bound.is_none(), "{e:?}");
    let v = e.params[key];
    assert!((v - truth).abs() <= 0.15 * truth.abs() + 1e-9, "{key} fitted {v}, truth {truth}");
    assert!(after - floor <= 0.5 * (before - floor), "gap {before} -> {after} against the floor {floor}");
}

/// The delay refitted from 1 sample (the model's) to `truth_samples`.
///
/// The floor is the true model's own gap on this log: a delay changes the
/// closed loop's trajectory, and with it the floor a correct model reaches
/// (0.0273 for a rig without delay, 0.0257 with 2 samples, against the
/// clean 1-sample rig's 0.0262), so the clean log's floor would count part
/// of the floor itself as excess.
fn assert_delay_refit(truth_samples: usize) {
    let truth = RigParams { command_delay_samples: truth_samples, ..RigParams::thesis() };
    let d = diagnose_balancing(&truth, &[], SECONDS, 1);
    let mut true_model = nominal(Actuation::Current, &[]);
    true_model.set("effects.delay.command_delay_samples", truth_samples as f64).unwrap();
    let floor = sysid::gap(&d.experiment, &true_model).total();
    assert_refit_over_floor(&d, EffectId::Delay, "command_delay_samples", truth_samples as f64, floor);
}

// Issue 12: a wrong value of an effect that is on is corrected as a refit,
// not explained by a stand-in (with the rig's delay 2 samples against the
// model's 1, amp_lag was named before). Every effect is on in the model.
#[test]
fn delay_one_sample_long_is_refitted_from_a_balancing_log() {
    assert_delay_refit(2);
}

/// The refit 1 -> 0 samples: named since the replay predicts unrounded
/// readings from anchored starts (held-out gain 3.6 %; it was 2.91 %, under
/// the 3 % threshold, and the test was ignored).
#[test]
fn delay_one_sample_short_is_refitted_from_a_balancing_log() {
    assert_delay_refit(0);
}

/// report-rig with a 1 A current dead zone: the nominal of the dead-zone refits.
fn dead_zone_nominal() -> env_core::Profile {
    let mut n = nominal(Actuation::Current, &[]);
    n.set("effects.dead_zone.dead_zone_current_a", 1.0).unwrap();
    n
}

/// A dead zone 50 % larger than the model's, in a balancing log: the cart
/// slides only while pushed, so a larger dead zone and more Coulomb friction
/// fit about as well (Coulomb's single fit was the better one, 0.597 against
/// 0.542 held-out gain). Either the dead zone is refitted, or the one named
/// is reported ambiguous with it and the coast-down that separates them.
#[test]
fn dead_zone_50_percent_high_is_refitted_or_its_look_alike_reported_from_a_balancing_log() {
    let truth = RigParams { dead_zone_a: 1.5, ..RigParams::thesis() };
    let d = diagnose_balancing_against(&truth, &dead_zone_nominal(), SECONDS, 1);
    eprintln!("RESULT dead zone +50 %: named {:?}, ambiguous {:?}", d.outcome.named, d.outcome.ambiguous);
    let first = &d.outcome.named[0];
    if first.name == "dead_zone" {
        return assert_refit_over_floor(&d, EffectId::DeadZone, "dead_zone_current_a", 1.5, clean_gap());
    }
    let pair = d.outcome.ambiguous.iter().find(|a| a.effects.contains(&"dead_zone".to_string()) && a.effects.contains(&first.name));
    let pair = pair.unwrap_or_else(|| panic!("{} named, dead_zone neither named nor reported ambiguous: {:?}", first.name, d.outcome.ambiguous));
    assert!(pair.experiment.contains("coast-down"), "{pair:?}");
    let (before, after, floor) = (d.gap_before.total(), d.gap_after.total(), clean_gap());
    assert!(after - floor <= 0.5 * (before - floor), "gap {before} -> {after} against the floor {floor}");
}

/// A dead zone 50 % smaller than the model's, refitted from a balancing log.
#[test]
fn dead_zone_50_percent_low_is_refitted_from_a_balancing_log() {
    let truth = RigParams { dead_zone_a: 0.5, ..RigParams::thesis() };
    let d = diagnose_balancing_against(&truth, &dead_zone_nominal(), SECONDS, 1);
    assert_refit_over_floor(&d, EffectId::DeadZone, "dead_zone_current_a", 0.5, clean_gap());
}
