//! The identification loop: rounds of [`crate::round::Round`] from the
//! nominal profile, each naming the effect that closes the gap best if its
//! gain is significant ([`crate::fit`] states the rule), until a round
//! names nothing or `max_effects` are named; then what the data cannot
//! identify ([`crate::sensitivity`]).

use std::collections::BTreeMap;

use env_core::{EffectId, Profile};
use serde::Serialize;

use crate::candidates::{bound_of, Candidate};
use crate::contest::State;
use crate::experiment::Experiment;
use crate::fit::fit_cost;
use crate::lookalike::{undecided_partners, Ambiguity};
use crate::optimize::Minimum;
use crate::options::Options;
use crate::round::{round_candidates, Round, RoundRecord};
use crate::resolution::{below_resolution, BelowResolution};
use crate::seen::{seen_not_named, SeenNotNamed};
use crate::sensitivity::{unidentifiable, Unidentifiable};

/// An effect the loop named, with its parameters in the final profile.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NamedEffect {
    pub name: String,
    pub params: BTreeMap<String, f64>,
    /// For an effect that was on with a wrong value: what changed
    /// ("coulomb_n 5.29 -> 7.94 N, breakaway_n moved with it").
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refit: Option<String>,
    /// The fitted value sits on its search range's end ("high" or "low"):
    /// the truth may lie beyond, or another effect is being imitated.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_bound: Option<String>,
}

/// Everything the loop found.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub named: Vec<NamedEffect>,
    pub rounds: Vec<RoundRecord>,
    /// Effects not tried, with the reason.
    pub skipped: Vec<(String, String)>,
    pub calibrated: BTreeMap<String, f64>,
    pub profile: Profile,
    pub evaluations: usize,
    /// Look-alike pairs this data could not separate.
    pub ambiguous: Vec<Ambiguity>,
    /// Effects not named that this data cannot identify at typical size.
    pub unidentifiable: Vec<Unidentifiable>,
    /// Signed effects (an angle offset) not named, with the log's best
    /// estimate and the size from which it would name one.
    pub below_resolution: Vec<BelowResolution>,
    /// Effects the last round fitted, whose fit the data support, but
    /// whose gain is below the naming rule ([`crate::seen`]).
    pub seen_not_named: Vec<SeenNotNamed>,
    /// The naming threshold used (held-out RMS reduction, fraction).
    pub min_gain: f64,
}

/// Runs the loop from `nominal`: one [`Round`] after another, each from
/// the state the last one left.
pub fn identify(exp: &dyn Experiment, nominal: &Profile, max_abs_command: f64, opts: &Options) -> Outcome {
    let min_gain = opts.min_gain.unwrap_or_else(|| exp.default_min_gain());
    let round = Round { exp, opts, min_gain, max_abs_command };
    let skipped = not_tried(exp, nominal);
    let mut state = State::start(nominal, opts);
    let (mut rounds, mut evaluations, mut ambiguous) = (Vec::new(), 0usize, Vec::new());
    while state.named.len() < opts.max_effects {
        let Some(step) = round.step(&state, rounds.len() + 1, &mut ambiguous) else { break };
        evaluations += step.evaluations;
        rounds.push(step.record);
        let Some(next) = step.next else { break };
        state = next;
    }
    let State { profile, named, calibrated } = state;
    let candidates = round_candidates(exp, &profile, max_abs_command);
    let unidentifiable = unidentifiable(exp, &profile, &candidates, min_gain);
    let below_resolution = below_resolution(exp, &profile, &candidates, min_gain);
    let seen_not_named = last_round_seen(&rounds, &below_resolution, min_gain);
    let final_names: Vec<&str> = named.iter().map(|(c, _)| c.id.name()).collect();
    for a in rounds.iter().flat_map(|r| undecided_in(r, &final_names)) {
        if !ambiguous.iter().any(|b| same_pair(b, &a)) {
            ambiguous.push(a);
        }
    }
    let named = named.iter().map(|(c, _)| named_effect(exp, c, &profile)).collect();
    Outcome { named, rounds, skipped, calibrated, profile, evaluations, ambiguous, unidentifiable, below_resolution, seen_not_named, min_gain }
}

/// What the last round saw and did not name, if that round named nothing
/// (its candidates were fitted from the final profile; after a round that
/// named the last of `max_effects`, none were), less the effects reported
/// below resolution.
fn last_round_seen(rounds: &[RoundRecord], below: &[BelowResolution], min_gain: f64) -> Vec<SeenNotNamed> {
    let Some(last) = rounds.last().filter(|r| r.chosen.is_none()) else { return vec![] };
    let reported: Vec<&str> = below.iter().map(|b| b.effect.as_str()).collect();
    seen_not_named(&last.candidates, &last.rejected, min_gain, &reported)
}

/// The look-alikes of the effect `r` named that no joint fit decided
/// ([`undecided_partners`]).
fn undecided_in(r: &RoundRecord, final_names: &[&str]) -> Vec<Ambiguity> {
    let Some(chosen) = r.chosen.as_ref().and_then(|n| r.candidates.iter().find(|c| c.name == *n)) else { return vec![] };
    undecided_partners(chosen, &r.candidates, final_names)
}

fn same_pair(a: &Ambiguity, b: &Ambiguity) -> bool {
    let mut x = a.effects.clone();
    let mut y = b.effects.clone();
    x.sort();
    y.sort();
    x == y
}

/// The effects the data cannot show at all, with the reason: not tried.
fn not_tried(exp: &dyn Experiment, nominal: &Profile) -> Vec<(String, String)> {
    EffectId::ALL
        .iter()
        .filter(|id| !nominal.is_on(**id))
        .filter_map(|id| exp.why_not_identifiable(*id, nominal).map(|why| (id.name().to_string(), why)))
        .collect()
}

/// The summary entry of a named effect, with its refit and bound notes (the
/// bound judged as in its round, [`bound_of`], at its final value).
fn named_effect(exp: &dyn Experiment, c: &Candidate, profile: &Profile) -> NamedEffect {
    let v = profile.value(c.id, c.key);
    let unit = c.id.spec().params.iter().find(|p| p.key == c.key).map_or("", |p| p.unit);
    let refit = c.refit_from.map(|from| {
        let tied = c.tied.map_or(String::new(), |(id, key, _)| format!(", {key} moved with it to {:.4}", profile.value(id, key)));
        format!("{} {from} -> {v:.4} {unit}{tied}", c.key)
    });
    NamedEffect {
        name: c.id.name().into(),
        params: c.id.spec().params.iter().map(|s| (s.key.to_string(), profile.value(c.id, s.key))).collect(),
        refit,
        at_bound: final_bound(exp, c, profile, v).map(String::from),
    }
}

/// [`bound_of`] for a named effect at `v` in the final `profile`: the two
/// costs are simulated only where `v` is near an end.
fn final_bound(exp: &dyn Experiment, c: &Candidate, profile: &Profile, v: f64) -> Option<&'static str> {
    if c.near_end(v).is_none() {
        return c.at_bound(v);
    }
    let here = Minimum { value: v, cost: fit_cost(exp, Some(profile.clone())), evaluations: 1 };
    bound_of(c, here, &|end| fit_cost(exp, c.apply(profile, end)))
}
