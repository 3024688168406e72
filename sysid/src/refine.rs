//! Fitting a segment's start state for a model: Gauss-Newton on the
//! segment's residuals (and a prior, the [`Anchor`] in the measurements),
//! with a finite-difference Jacobian.
//!
//! Segments are fitted four at a time in lockstep ([`refine_group`]): each
//! keeps its own steps and stopping rule, and the runs of the four (their
//! base runs, then each round's trial steps) go side by side in the
//! simulator's lanes. Every lane is bit for bit a lone run, so a group's
//! fits are exactly the one-by-one fits; the lanes only make them cheaper.

use env_core::sensors::wrap_angle;
use env_core::Model;

use crate::data::Log;
use crate::segment::{local_start, predict_segment, segments4, segments_in_lanes, MeasuredStart, REST_HALF_WIDTH, STATE_FIT_HALF_WIDTH};

/// What the measurements around a segment's start say about its state: the
/// local fit ([`local_start`]) and a width per component (x m, x_dot m/s,
/// theta rad, theta_dot rad/s). It enters a segment's fit as a prior, one
/// residual per free component.
///
/// Why: without it a start is free to leave the measured state, and the
/// fit of a model that lacks an effect moved it by centimetres to absorb
/// the effect (a cart started 12 mm from its encoder reading); the next
/// model refined from there got stuck on the far side of a stick-slip
/// event, so the true model's gap came out 3x its floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Anchor {
    pub at: MeasuredStart,
    pub width: [f64; 4],
}

/// Standard errors of the local fit that an anchor's width allows: wide
/// enough for the local quadratic's bias where the cart's acceleration
/// changes (about a start's whole fitted correction on clean logs), narrow
/// enough to keep a start within a count or so of its measurement.
pub const ANCHOR_STANDARD_ERRORS: f64 = 4.0;

impl Anchor {
    /// The anchor of sample `i`, for readings with noise `sigmas` (x m,
    /// theta rad) every `period_s`: the widths are
    /// [`ANCHOR_STANDARD_ERRORS`] standard errors of the value and slope of
    /// a least-squares quadratic over 2 w + 1 samples, w =
    /// [`STATE_FIT_HALF_WIDTH`] (its value's error is 0.42 sigma; its
    /// slope's sigma / (period sqrt(sum tau^2))).
    pub fn at_sample(model: &Model, log: &Log, i: usize, sigmas: [f64; 2], period_s: f64) -> Anchor {
        let w = STATE_FIT_HALF_WIDTH as f64;
        let sum_tau2 = w * (w + 1.0) * (2.0 * w + 1.0) / 3.0;
        let (n, sum_tau4) = (2.0 * w + 1.0, (1..=STATE_FIT_HALF_WIDTH).map(|t| 2.0 * (t as f64).powi(4)).sum::<f64>());
        let value = (sum_tau4 / (n * sum_tau4 - sum_tau2 * sum_tau2)).sqrt();
        let slope = 1.0 / (period_s * sum_tau2.sqrt());
        let k = ANCHOR_STANDARD_ERRORS;
        let width = [k * value * sigmas[0], k * slope * sigmas[0], k * value * sigmas[1], k * slope * sigmas[1]];
        Anchor { at: local_start(model, log, i), width }
    }

    /// The prior's residual of component `j` of start `m`.
    fn residual(&self, m: &MeasuredStart, j: usize) -> f64 {
        let d = m[j] - self.at[j];
        (if j == 2 { wrap_angle(d) } else { d }) / self.width[j]
    }
}

/// A segment's start refined for a model, and that model's prediction from it.
#[derive(Debug, Clone, PartialEq)]
pub struct RefinedSegment {
    pub start: MeasuredStart,
    /// Predicted x and theta for the segment's samples.
    pub x_m: Vec<f64>,
    pub theta_rad: Vec<f64>,
}


/// One segment to fit: samples `start..end`, from `s0`, with its prior.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentJob {
    pub start: usize,
    pub end: usize,
    pub s0: MeasuredStart,
    pub anchor: Option<Anchor>,
}

/// Refines the start of samples `start..end` for `model` by up to `iters`
/// Gauss-Newton steps on the residuals of x and theta, each over its
/// `sigmas` (m, rad), and those of the `anchor` if given, from `s0`. A step
/// is kept only if it lowers the cost.
/// A cart whose encoder does not move at the segment's start keeps its
/// measured position and zero velocity: stick-slip models need exactly
/// zero for a stuck cart, and only the angle is free.
#[allow(clippy::too_many_arguments)]
pub fn refine_segment(
    model: &Model,
    log: &Log,
    start: usize,
    end: usize,
    s0: MeasuredStart,
    iters: usize,
    sigmas: [f64; 2],
    anchor: Option<&Anchor>,
) -> RefinedSegment {
    let job = SegmentJob { start, end, s0, anchor: anchor.copied() };
    refine_group(model, log, &[job], iters, sigmas).remove(0)
}

/// Finite-difference steps per start component (x m, x_dot m/s, theta
/// rad, theta_dot rad/s): small enough that a stuck cart stays stuck
/// (1 mm/s is below breakaway).
const STEPS: [f64; 4] = [1e-4, 1e-3, 1e-4, 1e-3];

/// Line-search scales: a step that does not lower the cost is halved (the
/// cost is only piecewise smooth with stick-slip), at most twice.
const SCALES: [f64; 3] = [1.0, 0.5, 0.25];

/// One segment's fit in progress.
struct Fit<'a> {
    job: &'a SegmentJob,
    free: &'static [usize],
    best: RefinedSegment,
    r0: Vec<f64>,
    /// Still stepping.
    active: bool,
}

impl Fit<'_> {
    /// The residuals of start `m` with predictions `x`, `th`.
    fn residuals(&self, log: &Log, sigmas: [f64; 2], m: &MeasuredStart, x: &[f64], th: &[f64]) -> Vec<f64> {
        residuals(log, self.job, self.free, sigmas, m, x, th)
    }
}

fn residuals(log: &Log, job: &SegmentJob, free: &[usize], sigmas: [f64; 2], m: &MeasuredStart, x: &[f64], th: &[f64]) -> Vec<f64> {
    let (start, end) = (job.start, job.end);
    (1..end - start)
        .map(|k| (x[k] - log.x_m[start + k]) / sigmas[0])
        .chain((1..end - start).map(|k| wrap_angle(th[k] - log.theta_rad[start + k]) / sigmas[1]))
        .chain(job.anchor.iter().flat_map(|a| free.iter().map(|&j| a.residual(m, j))))
        .collect()
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|e| e * e).sum::<f64>()
}

/// The free components of a job's start: the angle and its rate, and the
/// cart's position and velocity unless the cart rests at the start.
fn free_components(log: &Log, job: &SegmentJob) -> &'static [usize] {
    let rest_end = (job.start + REST_HALF_WIDTH + 1).min(job.end);
    let cart_rests = job.s0[1] == 0.0 && log.x_m[job.start..rest_end].iter().all(|v| *v == log.x_m[job.start]);
    if cart_rests {
        &[2, 3]
    } else {
        &[2, 3, 0, 1]
    }
}

/// Runs every (job, start) of `runs`: four of one length side by side in
/// the lanes, a lone or odd-length one by itself.
fn run_all(model: &Model, log: &Log, runs: &[(&SegmentJob, MeasuredStart)]) -> Vec<(Vec<f64>, Vec<f64>)> {
    let mut out = Vec::with_capacity(runs.len());
    for chunk in runs.chunks(4) {
        let len = chunk[0].0.end - chunk[0].0.start;
        if chunk.len() < 2 || chunk.iter().any(|(j, _)| j.end - j.start != len) {
            out.extend(chunk.iter().map(|(j, m)| predict_segment(model, log, j.start, j.end, *m)));
            continue;
        }
        // A short chunk fills its idle lanes with its first run.
        let lanes: [(usize, MeasuredStart); 4] = std::array::from_fn(|l| {
            let (j, m) = chunk[l.min(chunk.len() - 1)];
            (j.start, m)
        });
        out.extend(segments_in_lanes(model, log, lanes, len).into_iter().take(chunk.len()));
    }
    out
}

/// [`refine_segment`] for each of `jobs` (at most four for the lanes to
/// pay), in lockstep: the same fits, bit for bit.
pub fn refine_group(model: &Model, log: &Log, jobs: &[SegmentJob], iters: usize, sigmas: [f64; 2]) -> Vec<RefinedSegment> {
    let base: Vec<(&SegmentJob, MeasuredStart)> = jobs.iter().map(|j| (j, j.s0)).collect();
    let mut fits: Vec<Fit> = jobs
        .iter()
        .zip(run_all(model, log, &base))
        .map(|(job, (x, th))| {
            let free = free_components(log, job);
            let r0 = residuals(log, job, free, sigmas, &job.s0, &x, &th);
            Fit { job, free, best: RefinedSegment { start: job.s0, x_m: x, theta_rad: th }, r0, active: true }
        })
        .collect();
    for _ in 0..iters {
        // Each active fit's Gauss-Newton step from a fresh Jacobian.
        let mut steps: Vec<(usize, Vec<f64>, f64)> = Vec::new();
        for (k, fit) in fits.iter_mut().enumerate().filter(|(_, f)| f.active) {
            match gauss_newton(model, log, fit, sigmas) {
                Some((delta, linear)) => steps.push((k, delta, linear)),
                None => fit.active = false,
            }
        }
        // Line search, the trials of all fits side by side.
        let mut pending = steps;
        for scale in SCALES {
            if pending.is_empty() {
                break;
            }
            let trials: Vec<MeasuredStart> = pending.iter().map(|(k, delta, _)| stepped(&fits[*k], delta, scale)).collect();
            let runs: Vec<(&SegmentJob, MeasuredStart)> = pending.iter().zip(&trials).map(|((k, _, _), m)| (fits[*k].job, *m)).collect();
            let results = run_all(model, log, &runs);
            let mut still = Vec::new();
            for (((k, delta, linear), next), (x, th)) in pending.into_iter().zip(trials).zip(results) {
                let fit = &mut fits[k];
                let r = fit.residuals(log, sigmas, &next, &x, &th);
                let (before, after) = (cost(&fit.r0), cost(&r));
                if after < before {
                    (fit.best, fit.r0) = (RefinedSegment { start: next, x_m: x, theta_rad: th }, r);
                    // Converged once a step gains less than 0.1 %, or once a
                    // full step lands where the linearization said to within
                    // 0.1 %: the next step, from a Jacobian that barely
                    // changed, would gain less than that (the usual last
                    // step, saved: a Jacobian and a run of four).
                    let as_predicted = scale == 1.0 && (after - linear).abs() < 1e-3 * before;
                    fit.active = after < (1.0 - 1e-3) * before && !as_predicted;
                } else {
                    still.push((k, delta, linear));
                }
            }
            pending = still;
        }
        for (k, _, _) in pending {
            fits[k].active = false;
        }
        if fits.iter().all(|f| !f.active) {
            break;
        }
    }
    fits.into_iter().map(|f| f.best).collect()
}

/// A fit's start moved by `scale` times the step `delta` (taken off).
fn stepped(fit: &Fit, delta: &[f64], scale: f64) -> MeasuredStart {
    let mut next = fit.best.start;
    for (&j, d) in fit.free.iter().zip(delta) {
        next[j] -= scale * d;
    }
    next[2] = wrap_angle(next[2]);
    next
}

/// The Gauss-Newton step of a fit and the cost its linearization predicts
/// after it; `None` if the Jacobian's columns are dependent.
///
/// A fresh Jacobian every step: a chord method (one Jacobian for all
/// steps, one run per step) halved the time but stopped short, and biased
/// the fits towards the nominal model (Coulomb 5.29 N as 4.0). The
/// columns' runs go side by side (a cart at rest leaves two lanes idle).
fn gauss_newton(model: &Model, log: &Log, fit: &Fit, sigmas: [f64; 2]) -> Option<(Vec<f64>, f64)> {
    let (m, free) = (fit.best.start, fit.free);
    let nudged = [0, 1, 2, 3].map(|c| {
        let mut mj = m;
        mj[free[c % free.len()]] += STEPS[free[c % free.len()]];
        mj
    });
    let runs = segments4(model, log, fit.job.start, fit.job.end, nudged);
    let cols: Vec<Vec<f64>> = free
        .iter()
        .zip(&runs)
        .zip(&nudged)
        .map(|((&j, (x, th)), mj)| fit.residuals(log, sigmas, mj, x, th).iter().zip(&fit.r0).map(|(a, b)| (a - b) / STEPS[j]).collect())
        .collect();
    let delta = gauss_newton_step(&cols, &fit.r0)?;
    let linear = linear_cost(&cols, &fit.r0, &delta);
    Some((delta, linear))
}

/// The Gauss-Newton step `(J'J)^-1 J'r` for Jacobian columns `cols`
/// (at most 4 unknowns), `None` if the columns are dependent.
fn gauss_newton_step(cols: &[Vec<f64>], r: &[f64]) -> Option<Vec<f64>> {
    let j = nalgebra::DMatrix::from_fn(r.len(), cols.len(), |i, c| cols[c][i]);
    let jt = j.transpose();
    let step = (&jt * &j).cholesky()?.solve(&(jt * nalgebra::DVector::from_column_slice(r)));
    Some(step.iter().copied().collect())
}

/// The cost `|r - J delta|^2` that the linearization (Jacobian columns
/// `cols`) predicts after the Gauss-Newton step `delta`.
fn linear_cost(cols: &[Vec<f64>], r: &[f64], delta: &[f64]) -> f64 {
    (0..r.len()).map(|i| r[i] - cols.iter().zip(delta).map(|(c, d)| c[i] * d).sum::<f64>()).map(|e| e * e).sum()
}
