//! Fitting one candidate: its value on all samples, its held-out cost by
//! cross-validation, and the gain and information criterion that say
//! whether it is significant; and the joint refit of the effects named so
//! far (with the calibrations).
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

use env_core::Profile;
use serde::Serialize;

use crate::candidates::{bound_of, Candidate, Scale};
use crate::experiment::{score, Experiment, Score};
use crate::optimize::{minimize_joint, minimize_segments, Depth, Minimum, Range1, GRID_POINTS};
use crate::options::Calibration;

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

/// The cost of a profile over all samples (see [`Samples::cost_of`]).
pub(crate) fn fit_cost(exp: &dyn Experiment, p: Option<Profile>) -> f64 {
    Samples::All.cost_of(p.map(|p| score(exp, &p)).as_ref())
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

/// A candidate is cross-validated when its in-sample gain reaches this
/// share of the naming threshold. Why below the threshold itself: an
/// effect short of the rule is still listed as seen ([`crate::seen`]) when
/// its held-out gain reaches this share, and an in-sample gain alone cannot
/// tell an effect from a candidate that absorbs the model's mismatch (a
/// pivot's dry friction gained 4-7 % in sample on clean reference-engine
/// logs, a missed breakaway 9.5-9.7 %).
pub const CROSS_VALIDATION_SHARE: f64 = 0.5;

/// The cost of `profile` before a candidate is added: its cost over all
/// samples, how many samples, and whether the experiment splits them.
#[derive(Debug, Clone, Copy)]
pub struct Base {
    pub cost: f64,
    pub samples: usize,
    pub split: bool,
}

impl Base {
    pub fn of(s: &Score) -> Base {
        Base { cost: s.all().cost(), samples: s.all().samples(), split: s.split }
    }
}

/// A candidate's fit (see [`fit_candidate`]).
#[derive(Debug, Clone, Copy)]
pub struct Fit {
    pub value: f64,
    /// Held-out cost (all samples' where the experiment does not split,
    /// or where the in-sample gain is already below the naming threshold).
    pub held_out: f64,
    /// The cost over all samples at the fitted value (in sample).
    pub in_sample: f64,
    /// Whether `held_out` was cross-validated (else it is the in-sample cost).
    pub cross_validated: bool,
    pub evaluations: usize,
    pub at_bound: Option<&'static str>,
}

/// One candidate's fit: the value fitted on all samples, and its held-out
/// cost by two-fold cross-validation (fit on one fold, score on the other,
/// both ways) where the experiment splits, else its cost on all samples.
///
/// Every simulation's score is cached, so the three fits share their coarse
/// grid; and a candidate whose in-sample gain is already below `min_gain`
/// by more than [`CROSS_VALIDATION_SHARE`] (a held-out gain is smaller
/// still) skips the cross-validation and is reported with its in-sample cost.
pub fn fit_candidate(exp: &dyn Experiment, profile: &Profile, c: &Candidate, base: Base, min_gain: f64) -> Fit {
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
    let all = |v| cost(v, Samples::All);
    let mut m_all = search_all(exp, c, &all, base, min_gain);
    if let Some(now) = c.refit_from.filter(|_| m_all.cost > base.cost) {
        // No grid point beats the value the profile has (a grid can straddle
        // a stick-slip valley): the refit finds nothing, rather than a worse value.
        m_all = Minimum { value: now, cost: base.cost, evaluations: m_all.evaluations };
    }
    let at_bound = bound_of(c, m_all, &all);
    let evaluations = || cache.lock().unwrap().len();
    if !base.split || rms_gain(base.cost, m_all.cost, base.samples) < CROSS_VALIDATION_SHARE * min_gain {
        return Fit { value: m_all.value, held_out: m_all.cost, in_sample: m_all.cost, cross_validated: false, evaluations: evaluations(), at_bound };
    }
    let m_fit = minimize_segments(&|v| cost(v, Samples::Fit), &segments, c.scale, Depth::Grids);
    let m_test = minimize_segments(&|v| cost(v, Samples::Test), &segments, c.scale, Depth::Grids);
    let held_out = cost(m_fit.value, Samples::Test) + cost(m_test.value, Samples::Fit);
    Fit { value: m_all.value, held_out, in_sample: m_all.cost, cross_validated: true, evaluations: evaluations(), at_bound }
}

/// The in-sample search of [`fit_candidate`]. Each search goes deeper only
/// where the last found enough of the gain that names an effect: a
/// candidate below that is reported, not named, and the shallower value is
/// as good a report (the costs are cached, so a deeper search reruns none
/// of them). The coarse grid is a screen only where the experiment's costs
/// have no valleys narrower than its cells.
fn search_all(exp: &dyn Experiment, c: &Candidate, all: &(dyn Fn(f64) -> f64 + Sync), base: Base, min_gain: f64) -> Minimum {
    let segments = c.segments();
    let enough = |m: &Minimum, share: f64| rms_gain(base.cost, m.cost, base.samples) >= share * min_gain;
    let mut m_all = minimize_segments(&all, &segments, c.scale, Depth::Coarse);
    let screened = |m: &Minimum| enough(m, SCREEN_GAIN_FRACTION) || enough(&half_cells(c, all, *m), SCREEN_GAIN_FRACTION);
    if !exp.wide_valleys() || screened(&m_all) {
        m_all = minimize_segments(&all, &segments, c.scale, Depth::Grids);
        if enough(&m_all, POLISH_GAIN_FRACTION) {
            m_all = minimize_segments(&all, &segments, c.scale, Depth::Polished);
        }
    }
    m_all
}

/// The coarse minimum `m`, or a point half a coarse cell either side of
/// it where one costs less: tried before the screen gives up on a
/// candidate. Why: a valley narrower than a cell can sit between two grid
/// points that cost about as much as the profile's own value. An angle
/// offset of 0.012 rad in a balancing log lies between the grid's 0 and
/// 0.025 rad (17 points over +-0.2): both cost about what the nominal
/// does, so the coarse minimum was the nominal's own 0, the screen saw no
/// gain, and the offset was never refined or named (0.018 rad, nearer a
/// grid point, was found within 2 %). Two evaluations per screened-out
/// candidate.
fn half_cells(c: &Candidate, all: &(dyn Fn(f64) -> f64 + Sync), m: Minimum) -> Minimum {
    if c.scale == Scale::Integer || !m.value.is_finite() {
        return m;
    }
    let (low, high) = c.segment_of(m.value);
    let r = Range1 { low, high, scale: c.scale };
    let (z, half) = (r.to_unit(m.value), 0.5 / (GRID_POINTS - 1) as f64);
    let mut best = m;
    for side in [z - half, z + half].into_iter().filter(|s| (0.0..=1.0).contains(s)) {
        let v = r.from_unit(side);
        let cost = all(v);
        if cost < best.cost {
            best = Minimum { value: v, cost, evaluations: best.evaluations + 1 };
        }
    }
    best
}

/// One candidate's result in one round.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CandidateResult {
    pub name: String,
    pub param: String,
    pub value: f64,
    /// Held-out RMS reduction, fraction (negative: worse); in sample where
    /// `held_out` is false.
    pub gain: f64,
    /// The RMS reduction on all samples at the fitted value, fraction.
    pub in_sample_gain: f64,
    /// Whether `gain` was measured on held-out data (cross-validated). A
    /// candidate whose in-sample gain is below the naming threshold is not
    /// cross-validated: its held-out gain would be smaller still.
    pub held_out: bool,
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

impl CandidateResult {
    /// The result of `c`'s `fit` against the cost before it (`base`):
    /// significant if both tests of the module's rule pass.
    pub fn of(c: &Candidate, fit: &Fit, base: Base, min_gain: f64) -> CandidateResult {
        let gain = rms_gain(base.cost, fit.held_out, base.samples);
        let bic = bic_delta(base.cost, fit.held_out, base.samples, 1);
        let in_sample_gain = rms_gain(base.cost, fit.in_sample, base.samples);
        CandidateResult {
            name: c.id.name().into(),
            param: c.key.into(),
            value: fit.value,
            gain,
            in_sample_gain,
            held_out: fit.cross_validated,
            bic_delta: bic,
            // Both gains: naming stays what it was before candidates short
            // of the rule in sample were cross-validated too.
            significant: gain >= min_gain && in_sample_gain >= min_gain && bic > 0.0,
            evaluations: fit.evaluations,
            refit_from: c.refit_from,
            at_bound: fit.at_bound.map(String::from),
        }
    }
}

/// Refits the named effects' continuous parameters and the calibrations
/// together (Nelder-Mead), starting from their current values. Returns the
/// number of cost evaluations (an upper bound).
pub fn refit(
    exp: &dyn Experiment,
    profile: &mut Profile,
    named: &[(Candidate, f64)],
    calibrate: &[Calibration],
    calibrated: &mut BTreeMap<String, f64>,
) -> usize {
    let mut paths = Vec::new();
    let mut ranges = Vec::new();
    let continuous: Vec<&Candidate> = named.iter().map(|(c, _)| c).filter(|c| c.scale != Scale::Integer).collect();
    for c in &continuous {
        paths.push(c.path());
        ranges.push(Range1 { low: c.low, high: c.high, scale: c.scale });
    }
    for cal in calibrate {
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
    for cal in calibrate {
        calibrated.insert(cal.path.clone(), profile.get(&cal.path).unwrap_or(f64::NAN));
    }
    (iters as usize) * (paths.len() + 1)
}
