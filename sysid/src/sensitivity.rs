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
//!
//! It also says from what size on the log would show the effect (the
//! first value of a ladder up the search range whose change reaches the
//! threshold): a balancing log with taps shows pivot damping of no size in
//! its search range, one that tracks a cart sine shows it from a few
//! hundredths of N m s/rad. Whether the log is too quiet, or the effect
//! too small, is the user's next decision.

use env_core::EffectId;
use rayon::prelude::*;
use serde::Serialize;

use crate::candidates::{Candidate, Scale};
use crate::experiment::{score, Experiment};
use crate::fit::rms_gain;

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
    /// The smallest size on the ladder [`SHOWS_FROM_STEP`] up the search
    /// range whose change reaches the threshold: about where this log
    /// begins to show the effect. `None`: nowhere in the search range.
    pub shows_from: Option<f64>,
    /// The search range's top (the ladder's last value).
    pub search_high: f64,
    /// The experiment whose log would identify it.
    pub experiment: String,
}

/// The experiment that identifies `id`: what to run on the rig so that the
/// effect's force or transform dominates some part of the log.
pub fn identifying_experiment(id: EffectId) -> &'static str {
    use EffectId::*;
    match id {
        PivotDamping | PivotCoulomb => "free swings of the hanging pendulum from about 0.3 rad with the cart at rest (the swing's decay is the pivot's friction alone); in closed loop, balancing while the cart tracks a sine of about 0.15 m every 1.5 s (`cartpend deploy --track-sine 0.15,1.5`: the pendulum then swings ~6x faster than with taps alone, and the pivot's friction, viscous or dry, works on that swing)",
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

/// Factor between the ladder's sizes in [`Unidentifiable::shows_from`]:
/// about where a log begins to show an effect, to within this factor, for
/// a few replays per effect.
pub const SHOWS_FROM_STEP: f64 = 4.0;

/// The effects among `candidates` (missing ones only, not refits) whose
/// typical size changes the residual of `exp` by less than `min_gain`,
/// with the size from which it would not. One replay per effect, and a
/// few more per effect reported.
pub fn unidentifiable(exp: &dyn Experiment, profile: &env_core::Profile, candidates: &[Candidate], min_gain: f64) -> Vec<Unidentifiable> {
    let base = score(exp, profile).all();
    let (base_cost, samples) = (base.cost(), base.samples());
    // The RMS change of `c` at `v`, the same as the naming rule's gain, either sign.
    let change_at = |c: &Candidate, v: f64| -> Option<f64> {
        let cost = score(exp, &c.apply(profile, v)?).all().cost();
        cost.is_finite().then(|| rms_gain(base_cost, cost, samples))
    };
    candidates
        .par_iter()
        .filter(|c| c.refit_from.is_none())
        .filter_map(|c| {
            let spec = c.id.spec().params.iter().find(|p| p.key == c.key)?;
            let typical = spec.default.clamp(c.low, c.high);
            let change = change_at(c, typical)?;
            (change.abs() < min_gain).then(|| Unidentifiable {
                effect: c.id.name().to_string(),
                param: c.key.to_string(),
                typical,
                unit: spec.unit.to_string(),
                change,
                shows_from: ladder(c, typical).into_iter().find(|&v| change_at(c, v).is_some_and(|g| g.abs() >= min_gain)),
                search_high: c.high,
                experiment: identifying_experiment(c.id).to_string(),
            })
        })
        .collect()
}

/// Sizes above `typical` up the search range of `c`, [`SHOWS_FROM_STEP`]
/// apart, ending on its top (whole numbers rounded, for a delay in samples).
fn ladder(c: &Candidate, typical: f64) -> Vec<f64> {
    // An unbounded range has no top to climb to (and 4x steps would take
    // ~500 replays to overflow): no ladder.
    if !c.high.is_finite() || typical >= c.high {
        return vec![];
    }
    let first = if typical > 0.0 { typical * SHOWS_FROM_STEP } else { c.high / SHOWS_FROM_STEP.powi(3) };
    let mut sizes: Vec<f64> = std::iter::successors(Some(first), |v| Some(v * SHOWS_FROM_STEP)).take_while(|v| *v < c.high).collect();
    sizes.push(c.high);
    if c.scale == Scale::Integer {
        sizes.iter_mut().for_each(|v| *v = v.round());
        sizes.dedup();
    }
    sizes
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(high: f64, scale: Scale) -> Candidate {
        Candidate { id: EffectId::PivotDamping, key: "pivot_damping_n_m_s_per_rad", low: 0.0, high, scale, refit_from: None, tied: None, lifts: None, split_at: None }
    }

    #[test]
    fn the_ladder_climbs_in_steps_of_four_to_the_search_ranges_top() {
        let close = |a: &[f64], b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        let l = ladder(&cand(0.05, Scale::Linear), 5e-4);
        assert!(close(&l, &[0.002, 0.008, 0.032, 0.05]), "{l:?}");
        // No typical size: from the top down three steps.
        let l = ladder(&cand(0.64, Scale::Linear), 0.0);
        assert!(close(&l, &[0.01, 0.04, 0.16, 0.64]), "{l:?}");
        assert_eq!(ladder(&cand(8.0, Scale::Integer), 1.0), vec![4.0, 8.0]);
        assert!(ladder(&cand(0.05, Scale::Linear), 0.05).is_empty());
        assert!(ladder(&cand(f64::INFINITY, Scale::Linear), 1.0).is_empty());
    }
}
