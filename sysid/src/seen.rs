//! "Seen, not named": an effect the last round fitted, whose fit the data
//! support, but whose gain falls short of the naming rule.
//!
//! Why: the rule names an effect on two tests ([`crate::fit`]): the
//! held-out BIC prefers it, and the held-out RMS residual falls by at least
//! the threshold (10 % open loop). An effect can pass the first by far and
//! miss the second, and it then appeared nowhere in the outputs: not named,
//! and not under "cannot identify" (the log does show it). With Coulomb
//! friction and stiction both missing from the nominal (issue 36, item 5),
//! a 30 s mixed log of the reference engine fitted the breakaway at 5.709 N
//! for 5.715 N with a held-out BIC delta of 1246, yet gained 5.1 % held out
//! against the 10 % rule: a silent miss. It is now listed with its value and
//! gains, for the user to confirm on a second log or the experiment named.

use env_core::EffectId;
use serde::Serialize;

use crate::fit::CandidateResult;
use crate::sensitivity::identifying_experiment;

/// An effect seen in the last round and not named.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeenNotNamed {
    pub effect: String,
    pub param: String,
    /// Its fitted value, on all samples.
    pub value: f64,
    pub unit: String,
    /// The value the profile had, for a refit of an effect already on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refit_from: Option<f64>,
    /// Its RMS reduction, fraction: held out where `held_out`, else in sample.
    pub gain: f64,
    pub held_out: bool,
    /// Its RMS reduction on all samples, fraction.
    pub in_sample_gain: f64,
    /// Held-out log-likelihood gain minus k ln n (positive: the BIC prefers it).
    pub bic_delta: f64,
    /// "high" or "low" if the fitted value sits on its search bound.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_bound: Option<String>,
    /// Why it was not named, in words.
    pub why: String,
    /// The experiment whose log would identify it.
    pub experiment: String,
}

/// A candidate is seen when the BIC prefers it and its held-out gain
/// reaches this share of the naming threshold (5 % open loop, 1.5 % closed
/// loop); on an experiment that does not split, its in-sample gain must
/// reach the threshold itself. The candidates are cross-validated from the
/// same share ([`crate::fit::CROSS_VALIDATION_SHARE`]).
///
/// Why these: the BIC alone does not do, its i.i.d. likelihood overstates
/// the evidence of a free run: on clean 30 s mixed logs of the reference
/// engine (seeds 1-6) a stiction refit of the right value (5.715 -> 5.753
/// N) gains 1.0-1.6 % in sample with BIC deltas of 230-380, and on a clean
/// 20 s one (seed 103 of `refit.rs`) a pivot's dry friction of 0.00016 N m
/// 4.0 % (BIC 652): a share of 0.3 listed it. The breakaway
/// missed above gains 9.5-9.7 % in sample (seeds 3, 4; BIC 2390-2440), or
/// 11.5 % in sample and 5.1 % held out (seed 2). On clean balancing logs
/// the best wrong candidate gains at most 0.02 % against 1.5 %.
pub const SEEN_SHARE: f64 = crate::fit::CROSS_VALIDATION_SHARE;

/// The candidates of the last round (`last`, fitted from the final profile)
/// that were not named but are seen (see [`SEEN_SHARE`]), except those in
/// `reported` (listed elsewhere: below resolution). `rejected` is the
/// round's significant candidates that made the gap worse (name, why),
/// `min_gain` the naming threshold.
pub fn seen_not_named(last: &[CandidateResult], rejected: &[(String, String)], min_gain: f64, reported: &[&str]) -> Vec<SeenNotNamed> {
    last.iter()
        .filter(|c| !reported.contains(&c.name.as_str()))
        .filter(|c| c.bic_delta > 0.0 && if c.held_out { c.gain >= SEEN_SHARE * min_gain } else { c.in_sample_gain >= min_gain })
        .filter_map(|c| {
            let id = EffectId::from_name(&c.name)?;
            let unit = id.spec().params.iter().find(|p| p.key == c.param).map_or("", |p| p.unit);
            let why = match rejected.iter().find(|(n, _)| *n == c.name) {
                Some((_, w)) => format!("significant, but {w} once added with the named effects refitted"),
                None if c.gain >= min_gain => "significant, but not the round's best".to_string(),
                None => format!(
                    "{} gain {:.1} % below the {:.0} % rule",
                    if c.held_out { "held-out" } else { "in-sample" },
                    100.0 * c.gain,
                    100.0 * min_gain
                ),
            };
            Some(SeenNotNamed {
                effect: c.name.clone(),
                param: c.param.clone(),
                value: c.value,
                unit: unit.to_string(),
                refit_from: c.refit_from,
                gain: c.gain,
                held_out: c.held_out,
                in_sample_gain: c.in_sample_gain,
                bic_delta: c.bic_delta,
                at_bound: c.at_bound.clone(),
                why,
                experiment: identifying_experiment(id).to_string(),
            })
        })
        .collect()
}
