//! "Below what this log resolves": for a signed effect the loop tried and
//! did not name (an angle offset), the log's best estimate of it and the
//! size below which no estimate could be named.
//!
//! Why: an offset of either sign is not told from its absence by
//! [`crate::sensitivity`]'s one-sided test. Added at its typical size, it
//! changes the residual a lot when the truth has the other sign (the model
//! moves away from it), so the log looks sensitive; yet an offset of
//! 0.0067 rad in a 20 s balancing log can gain less than the naming
//! threshold and go unnamed, with nothing in the report saying so (issue
//! 36, item 1). The cost of a sensor offset is close to a parabola in the
//! offset (the closed loop is linear about upright), so three replays, at
//! 0 and at plus and minus a probe size, give its curvature `k` and its
//! vertex; naming an offset `d` lowers the cost by `k d^2`, so the log
//! resolves offsets from `sqrt(-2 n ln(1 - min_gain) / k)` on (the cost is
//! minus twice the log-likelihood over `n` samples, [`rms_gain`]).

use rayon::prelude::*;
use serde::Serialize;

use crate::candidates::Candidate;
use crate::experiment::{score, Experiment};
use crate::fit::rms_gain;
use crate::sensitivity::identifying_experiment;

/// A signed effect not named, with what this log can say about it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BelowResolution {
    pub effect: String,
    pub param: String,
    pub unit: String,
    /// The log's best estimate: the vertex of the cost's parabola through
    /// 0 and plus and minus [`BelowResolution::probe`], within the search range.
    pub estimate: f64,
    /// The RMS reduction naming the estimate would bring, fraction (in
    /// sample: a held-out gain is smaller still).
    pub gain: f64,
    /// The size (either sign) from which a named value would reach the
    /// naming threshold; `None`: the cost does not rise either side, no size resolves.
    pub resolves_from: Option<f64>,
    /// The probe size (the catalog's typical value).
    pub probe: f64,
    /// The experiment whose log would identify it.
    pub experiment: String,
}

/// The signed effects among `candidates` (search range across zero, not a
/// refit) that were not named: three replays each.
pub fn below_resolution(exp: &dyn Experiment, profile: &env_core::Profile, candidates: &[Candidate], min_gain: f64) -> Vec<BelowResolution> {
    let base = score(exp, profile).all();
    let (c0, samples) = (base.cost(), base.samples());
    if !c0.is_finite() || samples == 0 {
        return vec![];
    }
    let cost_at = |c: &Candidate, v: f64| -> Option<f64> { Some(score(exp, &c.apply(profile, v)?).all().cost()).filter(|c| c.is_finite()) };
    candidates
        .par_iter()
        .filter(|c| c.refit_from.is_none() && c.low < 0.0 && c.high > 0.0)
        .filter_map(|c| {
            let spec = c.id.spec().params.iter().find(|p| p.key == c.key)?;
            let probe = spec.default.abs().min(c.high).min(-c.low);
            let (plus, minus) = (cost_at(c, probe)?, cost_at(c, -probe)?);
            let (estimate, drop, resolves_from) = parabola(c0, plus, minus, probe, samples, min_gain);
            Some(BelowResolution {
                effect: c.id.name().to_string(),
                param: c.key.to_string(),
                unit: spec.unit.to_string(),
                estimate: estimate.clamp(c.low, c.high),
                gain: rms_gain(c0, c0 - drop, samples),
                resolves_from,
                probe,
                experiment: identifying_experiment(c.id).to_string(),
            })
        })
        .collect()
}

/// From the costs at 0, `+h` and `-h`: the parabola's vertex, the cost
/// drop from 0 to it, and the size whose drop reaches `min_gain` over
/// `samples` (`None` where the parabola does not open upwards).
pub fn parabola(c0: f64, plus: f64, minus: f64, h: f64, samples: usize, min_gain: f64) -> (f64, f64, Option<f64>) {
    let k = (plus + minus - 2.0 * c0) / (2.0 * h * h);
    if !(k > 0.0) {
        let best = if plus < minus { h } else { -h };
        return (best, (c0 - plus.min(minus)).max(0.0), None);
    }
    let vertex = (minus - plus) / (4.0 * k * h);
    let needed = -2.0 * samples as f64 * (1.0 - min_gain).ln();
    (vertex, k * vertex * vertex, Some((needed / k).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_parabolas_vertex_and_resolution_come_back_from_three_points() {
        // cost = 100 + 4e6 (v - 0.003)^2 over 1000 samples, probed at +-0.01.
        let c = |v: f64| 100.0 + 4e6 * (v - 0.003) * (v - 0.003);
        let (vertex, drop, from) = parabola(c(0.0), c(0.01), c(-0.01), 0.01, 1000, 0.03);
        assert!((vertex - 0.003).abs() < 1e-12, "{vertex}");
        assert!((drop - (c(0.0) - c(0.003))).abs() < 1e-6, "{drop}");
        // A drop of -2000 ln 0.97 = 60.9 needs 4e6 d^2 = 60.9: d = 3.90e-3.
        let from = from.unwrap();
        assert!((from - (-2000.0 * 0.97f64.ln() / 4e6).sqrt()).abs() < 1e-12, "{from}");
        // Flat or falling both ways: no size resolves.
        assert_eq!(parabola(100.0, 99.0, 100.0, 0.01, 1000, 0.03).2, None);
    }
}
