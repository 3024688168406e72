//! "This log cannot identify X": for each effect the loop did not name, how
//! much an effect of typical size would change the residual.
//!
//! Why: "nothing named" means two different things. The model may be right,
//! or the log may not carry the effect's signal at all (a balancing log keeps
//! the pendulum's speed so low that pivot damping of the catalog's size moves
//! the angle by far less than its noise). A log is *sensitive* to an effect
//! when adding it at its catalog value (its typical size, moved into the
//! search range) changes the RMS residual by at least the naming threshold,
//! in either direction. Below that, the report says the log cannot identify
//! the effect, and names the experiment that would.

use env_core::EffectId;
use serde::Serialize;

use crate::candidates::Candidate;
use crate::experiment::{score, Experiment};

/// An effect the log cannot identify at typical size.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unidentifiable {
    pub effect: String,
    pub param: String,
    /// The typical value tried (the catalog's, within the search range).
    pub typical: f64,
    pub unit: String,
    /// RMS change of the residual that value makes, fraction (either sign).
    pub change: f64,
    /// The experiment whose log would identify it.
    pub experiment: String,
}

/// The experiment that identifies `id`: what to run on the rig so that the
/// effect's force or transform dominates some part of the log.
pub fn identifying_experiment(id: EffectId) -> &'static str {
    use EffectId::*;
    match id {
        PivotDamping | PivotCoulomb => "free swings of the hanging pendulum from about 0.3 rad with the cart at rest (the swing's decay is the pivot's friction alone)",
        AngleOffset => "a few seconds with the pendulum hanging at rest (its reading against pi is the offset)",
        Viscous | Coulomb | Stiction | Stribeck => "open-loop ramps and steps with the pendulum hanging (`cartpend sysid synth --excitation mix` shows the pattern): steady speeds separate the viscous and dry parts, starts from rest show the breakaway",
        DeadZone => "small commands and slow ramps from rest, open loop (`--excitation mix` ends with them)",
        Delay | AmpLag => "a chirp or a PRBS of the command, open loop (`--excitation chirp`, `--excitation prbs`)",
        MotorInertia => "short, fast steps of the command, open loop (`--excitation steps`)",
        Saturation => "commands beyond the amplifier's limit (`--amplitude` above it)",
        BackEmf => "voltage-drive ramps to a high cart speed (back-EMF grows with speed)",
        _ => "an open-loop log that excites it (`cartpend sysid synth --excitation mix`)",
    }
}

/// The effects among `candidates` (missing ones only, not refits) whose
/// typical size changes the residual of `exp` by less than `min_gain`.
/// One replay per effect.
pub fn unidentifiable(exp: &dyn Experiment, profile: &env_core::Profile, candidates: &[Candidate], min_gain: f64) -> Vec<Unidentifiable> {
    let base = score(exp, profile).all();
    let (base_cost, samples) = (base.cost(), base.samples());
    candidates
        .iter()
        .filter(|c| c.refit_from.is_none())
        .filter_map(|c| {
            let spec = c.id.spec().params.iter().find(|p| p.key == c.key)?;
            let typical = spec.default.clamp(c.low, c.high);
            let trial = c.apply(profile, typical)?;
            let cost = score(exp, &trial).all().cost();
            // The same RMS change as the naming rule's gain, either sign.
            let change = crate::select::rms_gain(base_cost, cost, samples);
            (cost.is_finite() && change.abs() < min_gain).then(|| Unidentifiable {
                effect: c.id.name().to_string(),
                param: c.key.to_string(),
                typical,
                unit: spec.unit.to_string(),
                change,
                experiment: identifying_experiment(c.id).to_string(),
            })
        })
        .collect()
}
