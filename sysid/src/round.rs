//! One round of the identification loop: fit every candidate, order the
//! significant ones (a look-alike pair decided by a joint fit first), try
//! the contenders, and name the one that leaves the lowest gap, if any
//! does not make the gap worse.

use env_core::{EffectId, Profile};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use crate::candidates::{candidate, refit_candidate, Candidate};
use crate::contest::{contenders, contest_note, try_named, State, Trial};
use crate::experiment::{gap, score, Experiment};
use crate::fit::{fit_candidate, Base, CandidateResult, Fit};
use crate::lookalike::{decide, Ambiguity, Fitted};
use crate::options::Options;

/// What one round did, as the summary records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoundRecord {
    pub candidates: Vec<CandidateResult>,
    pub chosen: Option<String>,
    /// Significant candidates not named because, added and refitted, they
    /// made the gap worse: (name, why).
    pub rejected: Vec<(String, String)>,
    /// How a look-alike pair was decided in this round, if one was.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub look_alikes: Option<String>,
    /// How contenders with gains alike were decided ([`crate::contest`]), if there were.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contest: Option<String>,
}

/// The round step: what every round of one identification shares.
pub struct Round<'a> {
    pub exp: &'a dyn Experiment,
    pub opts: &'a Options,
    /// The naming threshold (held-out RMS reduction, fraction).
    pub min_gain: f64,
    /// The largest command in the data: bounds the saturation search.
    pub max_abs_command: f64,
}

/// One round's outcome: its record, the state it leaves if it named an
/// effect, and the cost evaluations it spent.
pub struct Step {
    pub record: RoundRecord,
    pub next: Option<State>,
    pub evaluations: usize,
}

/// The candidates' fits of a round, with their results sorted by
/// held-out gain.
struct RoundFits {
    fits: Vec<(Candidate, Fit)>,
    results: Vec<CandidateResult>,
}

impl Round<'_> {
    /// Round number `number` from `state`; `None` when no candidate is
    /// left to fit (the loop ends). Pairs the data cannot separate are
    /// pushed onto `ambiguous`.
    pub fn step(&self, state: &State, number: usize, ambiguous: &mut Vec<Ambiguity>) -> Option<Step> {
        let cands = round_candidates(self.exp, &state.profile, self.max_abs_command);
        if cands.is_empty() {
            return None;
        }
        let base = Base::of(&score(self.exp, &state.profile));
        let fitted = self.fit_all(state, &cands, base, number);
        let mut evaluations = fitted.results.iter().map(|r| r.evaluations).sum::<usize>();
        let (order, look_alikes, joint) = try_order(self.exp, &state.profile, &fitted.fits, &fitted.results, ambiguous);
        let value_of = |best: &CandidateResult| -> (Candidate, f64) {
            let (c, fit) = fitted.fits.iter().find(|f| f.0.id.name() == best.name).unwrap().clone();
            let joint_value = joint.as_ref().filter(|(name, _)| *name == best.name).map(|(_, v)| *v);
            (c, joint_value.unwrap_or(fit.value))
        };
        let refitted = !state.named.is_empty() || !self.opts.calibrate.is_empty();
        let lead = contenders(&order, look_alikes.is_some(), refitted);
        let (mut tried, rejected, spent) = self.try_leading(state, &order, lead, &value_of);
        evaluations += spent;
        let lowest = (0..tried.len()).min_by(|&a, &b| tried[a].1.gap.total_cmp(&tried[b].1.gap));
        let contest = lowest.filter(|_| tried.len() >= 2).map(|k| contest_note(&tried, &tried[k].0.name));
        let chosen = lowest.map(|k| tried.swap_remove(k));
        let record = RoundRecord {
            candidates: fitted.results,
            chosen: chosen.as_ref().map(|b| b.0.name.clone()),
            rejected,
            look_alikes,
            contest,
        };
        let next = chosen.map(|(best, t)| {
            if self.opts.progress {
                eprintln!("named {} ({} = {:.5})", best.name, best.param, t.state.profile.value(t.c.id, t.c.key));
            }
            t.state
        });
        Some(Step { record, next, evaluations })
    }

    /// Every candidate fitted from `state` (in parallel, with a progress
    /// bar for round `number`), and their results by held-out gain.
    fn fit_all(&self, state: &State, cands: &[Candidate], base: Base, number: usize) -> RoundFits {
        let bar = progress_bar(self.opts.progress, cands.len() as u64, number);
        let fits: Vec<(Candidate, Fit)> = cands
            .par_iter()
            .map(|c| {
                let fit = fit_candidate(self.exp, &state.profile, c, base, self.min_gain);
                bar.set_message(format!("{} = {:.4}", c.id.name(), fit.value));
                bar.inc(1);
                (c.clone(), fit)
            })
            .collect();
        bar.finish_and_clear();
        let mut results: Vec<CandidateResult> = fits.iter().map(|(c, fit)| CandidateResult::of(c, fit, base, self.min_gain)).collect();
        results.sort_by(|a, b| b.gain.total_cmp(&a.gain));
        RoundFits { fits, results }
    }

    /// The trials of `order`'s leading candidates: every one of the `lead`
    /// contenders, and past them the first that does not make the gap worse
    /// (if no contender did). Returns the trials that kept the gap, the
    /// ones rejected (name, why) and the evaluations spent.
    fn try_leading(
        &self,
        state: &State,
        order: &[CandidateResult],
        lead: usize,
        value_of: &dyn Fn(&CandidateResult) -> (Candidate, f64),
    ) -> (Vec<(CandidateResult, Trial)>, Vec<(String, String)>, usize) {
        let gap_now = gap(self.exp, &state.profile).total();
        let (mut tried, mut rejected, mut evaluations) = (Vec::new(), Vec::new(), 0);
        for (k, best) in order.iter().enumerate() {
            if k >= lead && !tried.is_empty() {
                break;
            }
            let (c, v) = value_of(best);
            let Some(trial) = try_named(self.exp, state, self.opts, &c, v) else { continue };
            evaluations += trial.evaluations;
            if !(trial.gap <= gap_now) {
                rejected.push((best.name.clone(), format!("gap {gap_now:.5} -> {:.5}: worse", trial.gap)));
                continue;
            }
            tried.push((best.clone(), trial));
        }
        (tried, rejected, evaluations)
    }
}

/// The significant candidates in the order to try: by held-out gain, fits
/// on their search bound last, except that a best candidate's look-alike goes first when a joint fit
/// of the pair shows the look-alike is the one that moved
/// ([`crate::lookalike::decide`]); with the record's note, and the value
/// to name the first at when the pair's joint fit says both are needed.
fn try_order(
    exp: &dyn Experiment,
    profile: &Profile,
    fits: &[(Candidate, Fit)],
    results: &[CandidateResult],
    ambiguous: &mut Vec<Ambiguity>,
) -> (Vec<CandidateResult>, Option<String>, Option<(String, f64)>) {
    let mut order: Vec<CandidateResult> = results.iter().filter(|r| r.significant).cloned().collect();
    // A value on its search bound is more likely a stand-in for another
    // effect than the effect itself: interior fits go first (stable sort).
    order.sort_by_key(|r| r.at_bound.is_some());
    let gain_of = |name: &str| results.iter().find(|r| r.name == name).map_or(0.0, |r| r.gain);
    let fitted = |name: &str| fits.iter().find(|f| f.0.id.name() == name).map(|f| Fitted { c: &f.0, value: f.1.value, gain: gain_of(name) });
    let Some(a) = order.first().and_then(|r| fitted(&r.name)) else { return (order, None, None) };
    for k in 1..order.len() {
        let Some(b) = fitted(&order[k].name) else { continue };
        if let Some(d) = decide(exp, profile, &a, &b, ambiguous) {
            if d.b_first {
                let r = order.remove(k);
                order.insert(0, r);
            }
            let joint = d.a_joint.map(|v| (order[0].name.clone(), v));
            return (order, Some(d.why), joint);
        }
    }
    (order, None, None)
}

/// This round's candidates: every missing effect the data can show, and a
/// refit of every refittable effect already on.
pub fn round_candidates(exp: &dyn Experiment, profile: &Profile, max_abs_command: f64) -> Vec<Candidate> {
    let usable = |id: &&EffectId| exp.why_not_identifiable(**id, profile).is_none();
    let added = EffectId::ALL.iter().filter(|id| !profile.is_on(**id)).filter(usable).filter_map(|id| candidate(*id, profile, max_abs_command));
    let refits = EffectId::ALL.iter().filter(|id| profile.is_on(**id) && exp.can_refit(**id)).filter(usable).filter_map(|id| refit_candidate(*id, profile, max_abs_command));
    added.chain(refits).collect()
}

fn progress_bar(show: bool, len: u64, round: usize) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len);
    bar.set_style(
        ProgressStyle::with_template("round {prefix}: fitting {bar:30} {pos}/{len} candidates  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(round.to_string());
    bar
}
