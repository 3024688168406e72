//! Minimizers for the fit: a coarse grid then Brent's method in one
//! dimension, every value for whole numbers, Nelder-Mead for a joint refit.
//!
//! The costs are simulations with stick-slip, dead zones and limits: not
//! smooth, and not always unimodal over a wide range. A parallel grid finds
//! the right basin; Brent (argmin) then polishes inside the best grid cell.

use argmin::core::{CostFunction, Error, Executor, State};
use argmin::solver::brent::BrentOpt;
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;

/// How a search range is sampled (whole numbers: every value is tried).
pub use env_core::effects::SearchScale as Scale;

/// Points of the coarse grid over a 1-D range.
pub const GRID_POINTS: usize = 17;

/// A 1-D search range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range1 {
    pub low: f64,
    pub high: f64,
    pub scale: Scale,
}

impl Range1 {
    /// Maps the unit interval onto the range (geometrically for a log scale).
    pub fn from_unit(&self, z: f64) -> f64 {
        let z = z.clamp(0.0, 1.0);
        match self.scale {
            Scale::Log => (self.low.ln() + z * (self.high.ln() - self.low.ln())).exp(),
            Scale::Linear => self.low + z * (self.high - self.low),
            Scale::Integer => (self.low + z * (self.high - self.low)).round(),
        }
    }

    /// Inverse of [`Range1::from_unit`].
    pub fn to_unit(&self, v: f64) -> f64 {
        match self.scale {
            Scale::Log => (v.max(self.low).ln() - self.low.ln()) / (self.high.ln() - self.low.ln()),
            _ => (v - self.low) / (self.high - self.low),
        }
    }
}

/// The minimum found: argument and cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Minimum {
    pub value: f64,
    pub cost: f64,
    pub evaluations: usize,
}

/// Cost over the unit interval, for argmin.
struct UnitCost<'a, F: Fn(f64) -> f64> {
    f: &'a F,
    range: Range1,
}

impl<F: Fn(f64) -> f64> CostFunction for UnitCost<'_, F> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, z: &f64) -> Result<f64, Error> {
        Ok((self.f)(self.range.from_unit(*z)))
    }
}

/// How far a 1-D search goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    /// The coarse grid over the whole range only (a screen).
    Coarse,
    /// The coarse grid and the fine grid about its best point (enough
    /// where only the cost at the minimum matters, as in cross-validation).
    Grids,
    /// Both grids, then Brent's method inside the best cell.
    Polished,
}

/// Minimizes `f` over `range`: every value for integers, else parallel
/// coarse and fine grids and Brent's method inside the best cell.
pub fn minimize_1d<F: Fn(f64) -> f64 + Sync>(f: &F, range: Range1) -> Minimum {
    minimize_1d_with(f, range, Depth::Polished)
}

/// Like [`minimize_1d`], stopping at `depth` (integers: every value at any depth).
pub fn minimize_1d_with<F: Fn(f64) -> f64 + Sync>(f: &F, range: Range1, depth: Depth) -> Minimum {
    if range.scale == Scale::Integer {
        let values: Vec<f64> = (range.low as i64..=range.high as i64).map(|v| v as f64).collect();
        let costs: Vec<f64> = values.par_iter().map(|v| f(*v)).collect();
        let (i, c) = argmin_of(&costs);
        return Minimum { value: values[i], cost: c, evaluations: values.len() };
    }
    // Two grid passes (the whole range, then the best cell's neighbourhood):
    // stick-slip costs have narrow valleys that one coarse grid can straddle.
    let grid = |lo: f64, hi: f64| -> Vec<f64> { (0..GRID_POINTS).map(|k| lo + (hi - lo) * k as f64 / (GRID_POINTS - 1) as f64).collect() };
    let mut zs = grid(0.0, 1.0);
    let mut costs: Vec<f64> = zs.par_iter().map(|z| f(range.from_unit(*z))).collect();
    let (i, coarse_cost) = argmin_of(&costs);
    if depth == Depth::Coarse {
        return Minimum { value: range.from_unit(zs[i]), cost: coarse_cost, evaluations: GRID_POINTS };
    }
    let fine = grid(zs[i.saturating_sub(1)], zs[(i + 1).min(GRID_POINTS - 1)]);
    let fine_costs: Vec<f64> = fine.par_iter().map(|z| f(range.from_unit(*z))).collect();
    zs = fine;
    costs = fine_costs;
    let (i, grid_cost) = argmin_of(&costs);
    let (a, b) = (zs[i.saturating_sub(1)], zs[(i + 1).min(GRID_POINTS - 1)]);
    let mut best = Minimum { value: range.from_unit(zs[i]), cost: grid_cost, evaluations: 2 * GRID_POINTS };
    if depth != Depth::Polished {
        return best;
    }
    let solver = BrentOpt::new(a, b).set_tolerance(1e-4, 1e-5);
    let problem = UnitCost { f, range };
    if let Ok(res) = Executor::new(problem, solver).configure(|s| s.max_iters(20)).run() {
        let st = res.state();
        let evals = st.get_iter() as usize + 1;
        if let Some(z) = st.get_best_param() {
            if st.get_best_cost() < best.cost {
                best = Minimum { value: range.from_unit(*z), cost: st.get_best_cost(), evaluations: 2 * GRID_POINTS + evals };
            } else {
                best.evaluations += evals;
            }
        }
    }
    best
}

/// [`minimize_1d_with`] over each of `segments` (consecutive sub-ranges of
/// one range, same scale) on its own, the lowest kept: where the cost
/// changes its shape at a known value, a grid across it wastes its points.
pub fn minimize_segments<F: Fn(f64) -> f64 + Sync>(f: &F, segments: &[(f64, f64)], scale: Scale, depth: Depth) -> Minimum {
    let mut best = Minimum { value: f64::NAN, cost: f64::INFINITY, evaluations: 0 };
    for &(low, high) in segments {
        let m = minimize_1d_with(f, Range1 { low, high, scale }, depth);
        let evaluations = best.evaluations + m.evaluations;
        if m.cost < best.cost || best.value.is_nan() {
            best = m;
        }
        best.evaluations = evaluations;
    }
    best
}

/// Cost over unit coordinates of several ranges, for argmin.
struct JointCost<'a, F: Fn(&[f64]) -> f64> {
    f: &'a F,
    ranges: &'a [Range1],
}

impl<F: Fn(&[f64]) -> f64> JointCost<'_, F> {
    fn values(&self, z: &[f64]) -> Vec<f64> {
        z.iter().zip(self.ranges).map(|(z, r)| r.from_unit(*z)).collect()
    }
}

impl<F: Fn(&[f64]) -> f64> CostFunction for JointCost<'_, F> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, z: &Vec<f64>) -> Result<f64, Error> {
        // Outside the box: the cost at the clamped point plus a wall, so the
        // simplex comes back in.
        let wall: f64 = z.iter().map(|z| (z.clamp(0.0, 1.0) - z).abs()).sum();
        let c = (self.f)(&self.values(z));
        Ok(if wall > 0.0 { c + c.abs() * wall + wall } else { c })
    }
}

/// Refines several parameters together from `start` by Nelder-Mead.
pub fn minimize_joint<F: Fn(&[f64]) -> f64 + Sync>(f: &F, ranges: &[Range1], start: &[f64], max_iters: u64) -> (Vec<f64>, f64) {
    let problem = JointCost { f, ranges };
    let z0: Vec<f64> = start.iter().zip(ranges).map(|(v, r)| r.to_unit(*v)).collect();
    let c0 = f(start);
    let mut simplex = vec![z0.clone()];
    for j in 0..z0.len() {
        let mut z = z0.clone();
        z[j] += if z[j] > 0.5 { -0.05 } else { 0.05 };
        simplex.push(z);
    }
    let Ok(solver) = NelderMead::new(simplex).with_sd_tolerance(1e-6) else { return (start.to_vec(), c0) };
    match Executor::new(problem, solver).configure(|s| s.max_iters(max_iters)).run() {
        Ok(res) => {
            let st = res.state();
            match st.get_best_param() {
                Some(z) if st.get_best_cost() < c0 => {
                    let p = JointCost { f, ranges };
                    (p.values(z), st.get_best_cost())
                }
                _ => (start.to_vec(), c0),
            }
        }
        Err(_) => (start.to_vec(), c0),
    }
}

fn argmin_of(costs: &[f64]) -> (usize, f64) {
    costs
        .iter()
        .copied()
        .enumerate()
        .fold((0, f64::INFINITY), |(bi, bc), (i, c)| if c < bc { (i, c) } else { (bi, bc) })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each segment is searched on its own and the lowest minimum wins,
    /// on whichever side of the split it lies; the evaluations add up.
    #[test]
    fn segments_are_searched_apart_and_the_lowest_minimum_is_kept() {
        let segs = [(0.0, 5.0), (5.0, 30.0)];
        for truth in [3.3, 21.7] {
            let f = |v: f64| (v - truth).powi(2);
            let m = minimize_segments(&f, &segs, Scale::Linear, Depth::Polished);
            assert!((m.value - truth).abs() < 1e-3, "truth {truth}: {m:?}");
            let one = minimize_1d(&f, Range1 { low: 0.0, high: 5.0, scale: Scale::Linear }).evaluations;
            assert!(m.evaluations > one, "{m:?}");
        }
    }

    /// Each depth goes on from the last: the coarse grid alone, then the
    /// fine grid about its best point, then Brent; each finds the minimum
    /// closer, with more evaluations.
    #[test]
    fn each_depth_refines_the_last() {
        let f = |v: f64| (v - 1.2).powi(2);
        let r = Range1 { low: 0.0, high: 10.0, scale: Scale::Linear };
        let [coarse, grids, polished] = [Depth::Coarse, Depth::Grids, Depth::Polished].map(|d| minimize_1d_with(&f, r, d));
        assert_eq!((coarse.evaluations, grids.evaluations), (GRID_POINTS, 2 * GRID_POINTS));
        assert!(polished.evaluations > grids.evaluations, "{polished:?}");
        assert!((coarse.value - 1.25).abs() < 1e-12, "{coarse:?}");
        let errors = [coarse, grids, polished].map(|m| (m.value - 1.2).abs());
        assert!(errors[1] < errors[0] && errors[2] < errors[1] && errors[2] < 1e-4, "{errors:?}");
    }

    /// A valley narrower than a grid cell of the whole range is found in
    /// the segment that holds it, where the whole range's grids miss it.
    #[test]
    fn a_narrow_valley_beside_the_split_is_found_in_its_segment() {
        // A broad bowl about 20 and a deeper, 0.05-wide notch at 5.29.
        let f = |v: f64| 1.0 + 0.001 * (v - 20.0).powi(2) - 2.0 * (-((v - 5.29) / 0.05).powi(2)).exp();
        let whole = minimize_1d(&f, Range1 { low: 0.0, high: 30.0, scale: Scale::Linear });
        let split = minimize_segments(&f, &[(0.0, 5.715), (5.715, 30.0)], Scale::Linear, Depth::Polished);
        assert!((split.value - 5.29).abs() < 0.01 && split.cost < 0.0, "{split:?}");
        assert!(whole.cost > split.cost, "whole {whole:?} against split {split:?}");
    }
}
