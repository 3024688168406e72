//! The identification loop: fit every missing effect, name the one that
//! closes the gap best if its gain is significant, add it, repeat.
//!
//! Each candidate's parameter is fitted on all samples. Its significance is
//! judged on held-out data where the experiment has it, by two-fold
//! cross-validation over the experiment's two folds (fit on one, score on the
//! other, both ways), else on all rows (independent static measurements), by
//! two tests that must both pass:
//! - the Bayesian information criterion on the held-out residual improves
//!   (the log-likelihood gain exceeds k ln n for k fitted parameters);
//! - the held-out RMS residual falls by at least `min_gain` (10 %, 3 % for closed-loop logs): residuals
//!   of a simulation are correlated in time, so the i.i.d. likelihood behind
//!   the BIC overstates the evidence, and an effect that only bends the
//!   prediction towards the noise must not be named.

use std::collections::{BTreeMap, HashMap};
use std::sync::Mutex;

use env_core::{EffectId, Profile};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;

use crate::candidates::{bound_of, candidate, refit_candidate, Candidate, Scale};
use crate::contest::{contenders, contest_note, try_named, State, Trial};
use crate::experiment::{gap, score, Experiment, Score};
use crate::lookalike::{decide, Ambiguity, Fitted};
use crate::optimize::{minimize_joint, minimize_segments, Depth, Minimum, Range1};

/// A rig constant freed in the joint refit (a calibration, not an effect):
/// e.g. the torque constant when fitting a force map.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub path: String,
    pub low: f64,
    pub high: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Smallest held-out RMS reduction (fraction) for an effect to be named;
    /// `None`: the experiment's default (10 % free run, 3 % closed loop).
    pub min_gain: Option<f64>,
    /// Stop after naming this many effects.
    pub max_effects: usize,
    /// Rig constants refitted together with the named effects.
    pub calibrate: Vec<Calibration>,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options { min_gain: None, max_effects: 6, calibrate: vec![], progress: false }
    }
}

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

/// One candidate's result in one round.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateResult {
    pub name: String,
    pub param: String,
    pub value: f64,
    /// Held-out RMS reduction, fraction (negative: worse).
    pub gain: f64,
    /// Held-out log-likelihood gain minus k ln n (positive: BIC prefers it).
    pub bic_delta: f64,
    pub significant: bool,
    pub evaluations: usize,
    /// The value the profile had, for a refit of an effect already on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refit_from: Option<f64>,
    /// "high" or "low" if the fitted value sits on its search bound.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub at_bound: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Round {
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

/// Everything the loop found.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub named: Vec<NamedEffect>,
    pub rounds: Vec<Round>,
    /// Effects not tried, with the reason.
    pub skipped: Vec<(String, String)>,
    pub calibrated: BTreeMap<String, f64>,
    pub profile: Profile,
    pub evaluations: usize,
    /// Look-alike pairs this data could not separate.
    pub ambiguous: Vec<Ambiguity>,
    /// Effects not named that this data cannot identify at typical size.
    pub unidentifiable: Vec<crate::sensitivity::Unidentifiable>,
}

/// RMS reduction (geometric mean over channels) for a drop of the
/// likelihood cost from `before` to `after` over `samples` samples.
pub fn rms_gain(before: f64, after: f64, samples: usize) -> f64 {
    1.0 - (-(before - after) / (2.0 * samples.max(1) as f64)).exp()
}

/// BIC difference for a drop of the cost from `before` to `after` with `k` added parameters.
pub fn bic_delta(before: f64, after: f64, samples: usize, k: usize) -> f64 {
    (before - after) - k as f64 * (samples.max(2) as f64).ln()
}

/// Which samples a cost is taken over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Samples {
    Fit,
    Test,
    All,
}

impl Samples {
    /// A score's cost over these samples, finite (1e300 for no score or a
    /// non-finite cost) so that the simplex arithmetic stays finite.
    fn cost_of(self, s: Option<&Score>) -> f64 {
        let c = s.map_or(f64::INFINITY, |s| match self {
            Samples::Fit => s.fit.cost(),
            Samples::Test => s.test.cost(),
            Samples::All => s.all().cost(),
        });
        if c.is_finite() {
            c
        } else {
            1e300
        }
    }
}

/// The cost of a profile over some samples (see [`Samples::cost_of`]).
fn cost_over(exp: &dyn Experiment, p: Option<Profile>, which: Samples) -> f64 {
    which.cost_of(p.map(|p| score(exp, &p)).as_ref())
}

fn fit_cost(exp: &dyn Experiment, p: Option<Profile>) -> f64 {
    cost_over(exp, p, Samples::All)
}

/// Fraction of `min_gain` a candidate's grid search must reach before
/// Brent's method polishes its value.
pub const POLISH_GAIN_FRACTION: f64 = 0.5;
/// Fraction of `min_gain` a candidate's coarse grid must reach before the
/// fine grid, where the experiment's valleys are wide
/// ([`Experiment::wide_valleys`]): the best wrong candidates of clean
/// balancing logs gain about 0.5 % at their minimum, a hidden effect 4 %
/// or more.
pub const SCREEN_GAIN_FRACTION: f64 = 0.25;

/// One candidate's fit: the value fitted on all samples, and its held-out
/// cost by two-fold cross-validation (fit on one fold, score on the other,
/// both ways) where the experiment splits, else its cost on all samples.
///
/// Every simulation's score is cached, so the three fits share their coarse
/// grid; and a candidate whose in-sample gain is already below `min_gain`
/// (a held-out gain is smaller still) skips the cross-validation and is
/// reported with its in-sample cost.
fn fit_candidate(exp: &dyn Experiment, profile: &Profile, c: &Candidate, split: bool, base: (f64, usize), min_gain: f64) -> Fit {
    let segments = c.segments();
    let cache: Mutex<HashMap<u64, Option<Score>>> = Mutex::new(HashMap::new());
    let scored = |v: f64| -> Option<Score> {
        if let Some(s) = cache.lock().unwrap().get(&v.to_bits()) {
            return s.clone();
        }
        let s = c.apply(profile, v).map(|p| score(exp, &p));
        cache.lock().unwrap().insert(v.to_bits(), s.clone());
        s
    };
    let cost = |v: f64, which: Samples| -> f64 { which.cost_of(scored(v).as_ref()) };
    // Each search goes deeper only where the last found enough of the gain
    // that names an effect: a candidate below that is reported, not named,
    // and the shallower value is as good a report (the costs are cached, so
    // a deeper search reruns none of them). The coarse grid is a screen only
    // where the experiment's costs have no valleys narrower than its cells.
    let all = |v| cost(v, Samples::All);
    let enough = |m: &Minimum, share: f64| rms_gain(base.0, m.cost, base.1) >= share * min_gain;
    let mut m_all = minimize_segments(&all, &segments, c.scale, Depth::Coarse);
    if !exp.wide_valleys() || enough(&m_all, SCREEN_GAIN_FRACTION) {
        m_all = minimize_segments(&all, &segments, c.scale, Depth::Grids);
        if enough(&m_all, POLISH_GAIN_FRACTION) {
            m_all = minimize_segments(&all, &segments, c.scale, Depth::Polished);
        }
    }
    if let Some(now) = c.refit_from.filter(|_| m_all.cost > base.0) {
        // No grid point beats the value the profile has (a grid can straddle
        // a stick-slip valley): the refit finds nothing, rather than a worse value.
        m_all = Minimum { value: now, cost: base.0, evaluations: m_all.evaluations };
    }
    let at_bound = bound_of(c, m_all, &all);
    let evaluations = || cache.lock().unwrap().len();
    if !split || rms_gain(base.0, m_all.cost, base.1) < min_gain {
        return Fit { value: m_all.value, held_out: m_all.cost, evaluations: evaluations(), at_bound };
    }
    let m_fit = minimize_segments(&|v| cost(v, Samples::Fit), &segments, c.scale, Depth::Grids);
    let m_test = minimize_segments(&|v| cost(v, Samples::Test), &segments, c.scale, Depth::Grids);
    let held_out = cost(m_fit.value, Samples::Test) + cost(m_test.value, Samples::Fit);
    Fit { value: m_all.value, held_out, evaluations: evaluations(), at_bound }
}

/// A candidate's fit (see [`fit_candidate`]).
#[derive(Debug, Clone, Copy)]
struct Fit {
    value: f64,
    /// Held-out cost (all samples' where the experiment does not split).
    held_out: f64,
    evaluations: usize,
    at_bound: Option<&'static str>,
}

/// Runs the loop from `nominal`.
pub fn identify(exp: &dyn Experiment, nominal: &Profile, max_abs_command: f64, opts: &Options) -> Outcome {
    let min_gain = opts.min_gain.unwrap_or_else(|| exp.default_min_gain());
    let mut profile = nominal.clone();
    let mut named: Vec<(Candidate, f64)> = Vec::new();
    let mut rounds = Vec::new();
    let mut evaluations = 0usize;
    let mut skipped = Vec::new();
    for id in EffectId::ALL {
        if profile.is_on(*id) {
            continue;
        }
        if let Some(why) = exp.why_not_identifiable(*id, &profile) {
            skipped.push((id.name().to_string(), why));
        }
    }
    let mut calibrated: BTreeMap<String, f64> =
        opts.calibrate.iter().map(|c| (c.path.clone(), profile.get(&c.path).unwrap_or(f64::NAN))).collect();
    let mut current = score(exp, &profile);
    let mut ambiguous = Vec::new();
    while named.len() < opts.max_effects {
        let cands = round_candidates(exp, &profile, max_abs_command);
        if cands.is_empty() {
            break;
        }
        let bar = progress_bar(opts.progress, cands.len() as u64, rounds.len() + 1);
        let split = current.split;
        let (base, samples) = (current.all().cost(), current.all().samples());
        let fits: Vec<(Candidate, Fit)> = cands
            .par_iter()
            .map(|c| {
                let fit = fit_candidate(exp, &profile, c, split, (base, samples), min_gain);
                bar.set_message(format!("{} = {:.4}", c.id.name(), fit.value));
                bar.inc(1);
                (c.clone(), fit)
            })
            .collect();
        bar.finish_and_clear();
        let mut results: Vec<CandidateResult> = fits
            .iter()
            .map(|(c, fit)| {
                let gain = rms_gain(base, fit.held_out, samples);
                let bic = bic_delta(base, fit.held_out, samples, 1);
                CandidateResult {
                    name: c.id.name().into(),
                    param: c.key.into(),
                    value: fit.value,
                    gain,
                    bic_delta: bic,
                    significant: gain >= min_gain && bic > 0.0,
                    evaluations: fit.evaluations,
                    refit_from: c.refit_from,
                    at_bound: fit.at_bound.map(String::from),
                }
            })
            .collect();
        evaluations += results.iter().map(|r| r.evaluations).sum::<usize>();
        results.sort_by(|a, b| b.gain.total_cmp(&a.gain));
        let gap_now = gap(exp, &profile).total();
        let mut rejected = Vec::new();
        let (order, look_alikes, joint) = try_order(exp, &profile, &fits, &results, &mut ambiguous);
        let value_of = |best: &CandidateResult| -> (Candidate, f64) {
            let (c, fit) = fits.iter().find(|f| f.0.id.name() == best.name).unwrap().clone();
            let joint_value = joint.as_ref().filter(|(name, _)| *name == best.name).map(|(_, v)| *v);
            (c, joint_value.unwrap_or(fit.value))
        };
        let state = State { profile: &profile, named: &named, calibrated: &calibrated };
        let lead = contenders(&order, look_alikes.is_some(), !named.is_empty() || !opts.calibrate.is_empty());
        // Every contender is tried; past them, the first candidate that does
        // not make the gap worse (if no contender did) ends the search.
        let mut tried: Vec<(CandidateResult, Trial)> = Vec::new();
        for (k, best) in order.iter().enumerate() {
            if k >= lead && !tried.is_empty() {
                break;
            }
            let (c, v) = value_of(best);
            let Some(trial) = try_named(exp, &state, opts, &c, v) else { continue };
            evaluations += trial.evaluations;
            if !(trial.gap <= gap_now) {
                rejected.push((best.name.clone(), format!("gap {gap_now:.5} -> {:.5}: worse", trial.gap)));
                continue;
            }
            tried.push((best.clone(), trial));
        }
        let lowest = (0..tried.len()).min_by(|&a, &b| tried[a].1.gap.total_cmp(&tried[b].1.gap));
        let contest = lowest.filter(|_| tried.len() >= 2).map(|k| contest_note(&tried, &tried[k].0.name));
        let chosen = lowest.map(|k| tried.swap_remove(k)).map(|(best, t)| {
            (profile, named, calibrated) = (t.profile, t.named, t.calibrated);
            (best, t.c)
        });
        rounds.push(Round { candidates: results, chosen: chosen.as_ref().map(|b| b.0.name.clone()), rejected, look_alikes, contest });
        let Some((best, c)) = chosen else { break };
        current = score(exp, &profile);
        if opts.progress {
            eprintln!("named {} ({} = {:.5})", best.name, best.param, profile.value(c.id, c.key));
        }
    }
    let unidentifiable = crate::sensitivity::unidentifiable(exp, &profile, &round_candidates(exp, &profile, max_abs_command), min_gain);
    let named = named.iter().map(|(c, _)| named_effect(exp, c, &profile)).collect();
    Outcome { named, rounds, skipped, calibrated, profile, evaluations, ambiguous, unidentifiable }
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
fn round_candidates(exp: &dyn Experiment, profile: &Profile, max_abs_command: f64) -> Vec<Candidate> {
    let usable = |id: &&EffectId| exp.why_not_identifiable(**id, profile).is_none();
    let added = EffectId::ALL.iter().filter(|id| !profile.is_on(**id)).filter(usable).filter_map(|id| candidate(*id, profile, max_abs_command));
    let refits = EffectId::ALL.iter().filter(|id| profile.is_on(**id) && exp.can_refit(**id)).filter(usable).filter_map(|id| refit_candidate(*id, profile, max_abs_command));
    added.chain(refits).collect()
}

/// Records a named candidate; a refit of an effect named earlier in this
/// run replaces that entry (keeping the first value it was refitted from).
pub(crate) fn note_named(named: &mut Vec<(Candidate, f64)>, c: &Candidate, v: f64) {
    if let Some(k) = named.iter().position(|(n, _)| n.id == c.id) {
        let from = named[k].0.refit_from;
        named[k] = (Candidate { refit_from: from, ..c.clone() }, v);
    } else {
        named.push((c.clone(), v));
    }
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

/// Refits the named effects' continuous parameters and the calibrations
/// together (Nelder-Mead), starting from their current values. Returns the
/// number of cost evaluations (an upper bound).
pub(crate) fn refit(
    exp: &dyn Experiment,
    profile: &mut Profile,
    named: &[(Candidate, f64)],
    opts: &Options,
    calibrated: &mut BTreeMap<String, f64>,
) -> usize {
    let mut paths = Vec::new();
    let mut ranges = Vec::new();
    let continuous: Vec<&Candidate> = named.iter().map(|(c, _)| c).filter(|c| c.scale != Scale::Integer).collect();
    for c in &continuous {
        paths.push(c.path());
        ranges.push(Range1 { low: c.low, high: c.high, scale: c.scale });
    }
    for cal in &opts.calibrate {
        paths.push(cal.path.clone());
        ranges.push(Range1 { low: cal.low, high: cal.high, scale: Scale::Linear });
    }
    if paths.is_empty() {
        return 0;
    }
    let start: Vec<f64> = paths.iter().map(|p| profile.get(p).unwrap()).collect();
    let base = profile.clone();
    // Named effects through their candidates (tied parameters move along),
    // then the calibrations.
    let build = |v: &[f64]| -> Option<Profile> {
        let mut p = base.clone();
        for (c, x) in continuous.iter().zip(v) {
            p = c.apply(&p, *x)?;
        }
        for (path, x) in paths.iter().zip(v).skip(continuous.len()) {
            p.set(path, *x).ok()?;
        }
        p.validate().ok()?;
        Some(p)
    };
    let f = |v: &[f64]| fit_cost(exp, build(v));
    let iters = (40 * paths.len()).min(150) as u64;
    let (best, _) = minimize_joint(&f, &ranges, &start, iters);
    if let Some(p) = build(&best) {
        *profile = p;
    }
    for cal in &opts.calibrate {
        calibrated.insert(cal.path.clone(), profile.get(&cal.path).unwrap_or(f64::NAN));
    }
    (iters as usize) * (paths.len() + 1)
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
