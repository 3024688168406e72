//! The benchmark sweep: controllers x actuation modes x model variants x seeds.
//!
//! Variants are built from the effect catalog: the full default profile, the
//! default with each of its effects removed in turn, the ideal rigid body, and
//! the `report-identified` profile.

use rayon::prelude::*;
use serde::Serialize;

use env_core::{Actuation, ConfigError, EffectId, Profile, Scenario};

use crate::controllers::{Controller, EnergySwingUp, ForceMap, IntegralLqr, ReportCase, StateFeedback};
use crate::metrics::{figures, Figures};
use crate::reference::Reference;
use crate::rollout::{self, Trajectory};

/// A model variant of the sweep.
#[derive(Debug, Clone)]
pub struct Variant {
    /// `full`, `no-<effect>`, `ideal` or `report-identified`.
    pub name: String,
    /// The removed effect, for ablation rows.
    pub removed: Option<&'static str>,
    pub profile: Profile,
}

/// The sweep's variants of `base` (its actuation is replaced per run).
pub fn variants(base: &Profile) -> Result<Vec<Variant>, ConfigError> {
    let mut out = vec![Variant { name: "full".into(), removed: None, profile: base.clone() }];
    for id in EffectId::ALL.iter().copied().filter(|e| base.is_on(*e)) {
        let mut p = base.clone();
        p.set_on(id, false);
        out.push(Variant { name: format!("no-{}", id.name()), removed: Some(id.name()), profile: p });
    }
    let mut ideal = Profile::ideal(base.actuation);
    ideal.rig = base.rig.clone();
    out.push(Variant { name: "ideal".into(), removed: None, profile: ideal });
    out.push(Variant { name: "report-identified".into(), removed: None, profile: Profile::builtin("report-identified")? });
    Ok(out)
}

/// Whether removing `v`'s effect changes nothing under `act`: the profile
/// without it compiles to the same model as `base` (the report rig's dead
/// zone is 0 A in current mode and only acts in voltage mode; back-EMF acts
/// only in voltage mode, the current loop absorbs it). Such a row
/// would repeat the full model's, so the default sweep leaves it out.
pub fn is_noop(v: &Variant, base: &Profile, act: Actuation) -> bool {
    let model = |p: &Profile| {
        let mut p = p.clone();
        p.actuation = act;
        env_core::Model::from_profile(&p).ok()
    };
    v.removed.is_some() && model(&v.profile).is_some() && model(&v.profile) == model(base)
}

/// The variants of `base` that differ from the full model under `act`.
pub fn variants_for(base: &Profile, act: Actuation) -> Result<Vec<Variant>, ConfigError> {
    Ok(variants(base)?.into_iter().filter(|v| !is_noop(v, base, act)).collect())
}

/// The Rust controllers of the benchmark for one actuation mode.
pub fn controller_names(actuation: Actuation) -> Vec<&'static str> {
    match actuation {
        Actuation::Voltage => vec!["lqr-voltage-filtered", "lqr-integral-voltage"],
        _ => vec!["lqr-current-unfiltered", "lqr-current-filtered", "lqr-current-deadzone", "lqr-integral-current"],
    }
}

/// The integral LQR that follows Track's default reference, the baseline a
/// learned Track policy is compared with (not in the Balance sweep: it
/// would chase a sine there).
pub fn track_controller_name(actuation: Actuation) -> &'static str {
    match actuation {
        Actuation::Voltage => "lqi-track-voltage",
        _ => "lqi-track-current",
    }
}

/// SwingUp's designed controller, the peer a learned SwingUp policy is compared
/// with: the energy pump of [`EnergySwingUp`] handing over to the report's filtered
/// current LQR, on the voltage drive through the armature's voltage with the
/// back-EMF added.
pub fn swingup_controller_name(actuation: Actuation) -> Option<&'static str> {
    match actuation {
        Actuation::Voltage => Some(SWINGUP_VOLTAGE),
        _ => Some(SWINGUP_CURRENT),
    }
}

const SWINGUP_CURRENT: &str = "swingup-energy-current";
const SWINGUP_VOLTAGE: &str = "swingup-energy-voltage";

/// The swing-up for the voltage drive: the same pump, servo and catch as the
/// current drive's, every force through the armature's Ohm's law with the
/// back-EMF of the measured cart speed added (the profile's R, k_T, r and k_e)
/// and the amplifier's dead zone. The swing's force is held to the current
/// drive's 12 A (27 N): with the 36 V amplifier's 74 N the same pump sent 10
/// of 12 protocol starts over the top, uncaught.
fn swingup_voltage(profile: &Profile) -> EnergySwingUp {
    use env_core::effects::kinds::{BackEmf, DeadZone};
    use env_core::EffectId;
    let rc = profile.rig_constants();
    let r = rc.pulley_radius_m;
    let k_e = if profile.is_on(EffectId::BackEmf) { profile.values::<BackEmf>().back_emf_v_s_per_rad } else { 0.0 };
    let dead_zone_v = if profile.is_on(EffectId::DeadZone) { profile.values::<DeadZone>().dead_zone_voltage_v } else { 0.0 };
    let map = ForceMap::Voltage { volts_per_newton: rc.armature_resistance_ohm * r / rc.torque_constant_n_m_per_a, dead_zone_v };
    // The catch drives a force as the current drive's does: the report's
    // filtered current gains as forces (A / k_F) through the same map, the
    // back-EMF added to every command (`emf_per_m_s`).
    let case = ReportCase::CurrentFiltered;
    let k_f = ForceMap::REPORT_AMPS_PER_NEWTON;
    let balance = StateFeedback { k: case.table7_gain().map(|g| g / k_f), map, label: "lqr-current-filtered-as-force".into() };
    EnergySwingUp {
        label: SWINGUP_VOLTAGE.into(),
        emf_per_m_s: k_e / r,
        max_swing_force_n: 12.0 / k_f,
        ..EnergySwingUp::for_profile(profile, balance, map)
    }
}

/// The swing-up for the current drive: the swing's force through the ideal map
/// (the rail's friction is in its feed-forward), the catch by the filtered gains
/// through the dead-zone compensated map (its 2.51 A offset breaks the cart free; the
/// dead-zone weights of Table 7 leave the cart too loose to stop a fast catch).
fn swingup_current(profile: &Profile) -> EnergySwingUp {
    let case = ReportCase::CurrentFiltered;
    let balance = StateFeedback { k: case.table7_gain(), map: ForceMap::REPORT_DEAD_ZONE, label: case.name().into() };
    EnergySwingUp { label: SWINGUP_CURRENT.into(), ..EnergySwingUp::for_profile(profile, balance, ForceMap::REPORT_IDEAL) }
}

/// Track's default reference, as the baselines' reference type.
fn track_reference() -> Reference {
    let r = env_core::TaskKind::Track.defaults().reference.expect("Track has a reference");
    Reference::Sine { amplitude_m: r.amplitude_m, period_s: r.period_s }
}

/// Builds a named controller for `profile` (the integral designs use its
/// constants).
pub fn make_controller(name: &str, profile: &Profile) -> Result<Box<dyn Controller>, ConfigError> {
    if let Some(case) = ReportCase::ALL.iter().find(|c| c.name() == name) {
        return Ok(Box::new(case.controller()));
    }
    const Q_CURRENT: [f64; 5] = [55.0, 1.0, 580.0, 1.0, 20.0];
    const Q_VOLTAGE: [f64; 5] = [400.0, 1.0, 700.0, 1.0, 50.0];
    let integral_to = |act: Actuation, map: ForceMap, q: [f64; 5], reference: Reference| {
        let mut c = IntegralLqr::design(profile, act, q, map, reference)
            .ok_or_else(|| ConfigError::new("controller", format!("{name}: LQR design did not converge")))?;
        c.label = name.to_string();
        Ok(Box::new(c) as Box<dyn Controller>)
    };
    // Track's weights: the balance weights leave the cart's loop too slow for
    // an 8 s sine (rms error 0.16 m, more than the reference's own 0.14 m);
    // these came from a sweep of q_x and q_xdot on report-rig (rms 0.030 m
    // current, 0.043 m voltage; a larger q_x destabilizes the voltage loop).
    const Q_TRACK: [f64; 5] = [2.0e4, 100.0, 580.0, 1.0, 20.0];
    let centre = Reference::Constant { x_m: 0.0 };
    match name {
        "lqr-integral-current" => integral_to(Actuation::Current, ForceMap::REPORT_DEAD_ZONE, Q_CURRENT, centre),
        "lqr-integral-voltage" => integral_to(Actuation::Voltage, ForceMap::Direct, Q_VOLTAGE, centre),
        "lqi-track-current" => integral_to(Actuation::Current, ForceMap::REPORT_DEAD_ZONE, Q_TRACK, track_reference()),
        "lqi-track-voltage" => integral_to(Actuation::Voltage, ForceMap::Direct, Q_TRACK, track_reference()),
        SWINGUP_CURRENT => Ok(Box::new(swingup_current(profile))),
        SWINGUP_VOLTAGE => Ok(Box::new(swingup_voltage(profile))),
        _ => Err(ConfigError::new(
            "controller",
            format!(
                "unknown controller {name:?}; allowed: {}, {}, {}, {}, {SWINGUP_CURRENT}, {SWINGUP_VOLTAGE}",
                controller_names(Actuation::Current).join(", "),
                controller_names(Actuation::Voltage).join(", "),
                track_controller_name(Actuation::Current),
                track_controller_name(Actuation::Voltage)
            ),
        )),
    }
}

/// One row of the benchmark table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub controller: String,
    pub actuation: String,
    pub variant: String,
    pub removed_effect: Option<String>,
    pub seed: u64,
    #[serde(flatten)]
    pub figures: Figures,
}

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    pub base: Profile,
    pub actuations: Vec<Actuation>,
    /// Controller names per actuation; empty means [`controller_names`].
    pub controllers: Vec<String>,
    /// Variant names to keep; empty means all.
    pub variants: Vec<String>,
    pub seeds: Vec<u64>,
    pub seconds: f64,
    pub scenario: Scenario,
}

/// One job of the sweep, before it is run.
#[derive(Debug, Clone)]
pub struct Job {
    pub controller: String,
    pub actuation: Actuation,
    pub variant: Variant,
    pub seed: u64,
}

/// Expands a spec into jobs (so a caller can show progress or farm them out).
pub fn jobs(spec: &SweepSpec) -> Result<Vec<Job>, ConfigError> {
    let mut out = Vec::new();
    for &act in &spec.actuations {
        // Named variants run as asked; the default leaves out no-op ablations.
        let keep: Vec<Variant> = if spec.variants.is_empty() {
            variants_for(&spec.base, act)?
        } else {
            variants(&spec.base)?.into_iter().filter(|v| spec.variants.contains(&v.name)).collect()
        };
        let names: Vec<String> = if spec.controllers.is_empty() {
            controller_names(act).iter().map(|s| s.to_string()).collect()
        } else {
            spec.controllers.clone()
        };
        for c in names.iter().filter(|c| controller_names(act).contains(&c.as_str())) {
            for v in &keep {
                for &seed in &spec.seeds {
                    out.push(Job { controller: c.clone(), actuation: act, variant: v.clone(), seed });
                }
            }
        }
    }
    Ok(out)
}

/// Runs one job: the trajectory and its row.
pub fn run_job(job: &Job, scenario: &Scenario, seconds: f64) -> Result<(Row, Trajectory), ConfigError> {
    let mut p = job.variant.profile.clone();
    p.actuation = job.actuation;
    let mut c = make_controller(&job.controller, &p)?;
    let tr = rollout::run(&p, scenario, c.as_mut(), seconds, job.seed)?;
    let limit = if p.is_on(EffectId::SoftLimit) { p.values::<env_core::effects::kinds::SoftLimit>().soft_limit_m } else { 0.5 };
    let row = Row {
        controller: job.controller.clone(),
        actuation: job.actuation.as_str().into(),
        variant: job.variant.name.clone(),
        removed_effect: job.variant.removed.map(String::from),
        seed: job.seed,
        figures: figures(&tr, limit),
    };
    Ok((row, tr))
}

/// Runs every job on all local cores (rayon).
pub fn run(spec: &SweepSpec) -> Result<Vec<Row>, ConfigError> {
    let jobs = jobs(spec)?;
    jobs.par_iter().map(|j| run_job(j, &spec.scenario, spec.seconds).map(|(r, _)| r)).collect()
}
