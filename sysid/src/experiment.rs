//! What the fitting code needs from a data set: residuals of a profile's
//! predictions, per channel, and which samples are held out.
//!
//! Two kinds implement it: time-series logs replayed through the simulator
//! ([`crate::replay::TimeSeries`]) and the report's static tables predicted
//! by the steady-state parts of the same model ([`crate::statics`]). The
//! selection loop in [`crate::select`] sees only this trait.

use env_core::{EffectId, Profile};
use serde::Serialize;

/// A data set the model can be compared against.
pub trait Experiment: Sync {
    /// Channel names with units in them (`x_m`, `theta_rad`, `force_n`).
    fn channel_names(&self) -> Vec<&'static str>;
    /// Measured values per channel (for normalizing the gap).
    fn measured(&self) -> Vec<Vec<f64>>;
    /// Prediction minus measurement per channel and sample; NaN marks a
    /// sample that carries no information (a shooting segment's start).
    /// `None` if the profile cannot be compiled.
    fn residuals(&self, profile: &Profile) -> Option<Vec<Vec<f64>>>;
    /// The residuals the reported gap is measured on; by default the fitting
    /// residuals. A free-run log fits on restarted segments (see
    /// [`crate::replay::TimeSeries`]) but reports the gap of one free run.
    fn gap_residuals(&self, profile: &Profile) -> Option<Vec<Vec<f64>>> {
        self.residuals(profile)
    }
    /// Per sample: is it held out from fitting? All false means no split
    /// (independent rows: the information criterion alone decides).
    fn held_out(&self) -> Vec<bool>;
    /// Per channel, the RMS residual below which a prediction error carries
    /// no information: the measurement's own noise and resolution.
    fn floors(&self) -> Vec<f64>;
    /// Per channel, the RMS residual a model that predicts the data
    /// exactly would leave on the reported gap: by default the
    /// [`Experiment::floors`]. See [`floor_gap`].
    fn gap_floors(&self) -> Vec<f64> {
        self.floors()
    }
    /// Whether every cost valley over a parameter is wider than a coarse
    /// grid cell, so that a coarse grid that finds little gain anywhere
    /// has its answer. Not for a long free run with stick-slip, whose
    /// valleys can be 0.1 % of a range wide.
    fn wide_valleys(&self) -> bool {
        false
    }
    /// The smallest held-out RMS reduction that names an effect, unless the
    /// user sets one (see [`crate::select`]).
    fn default_min_gain(&self) -> f64 {
        0.10
    }
    /// Why an effect cannot be identified from this data, if it cannot.
    fn why_not_identifiable(&self, id: EffectId, profile: &Profile) -> Option<String>;
    /// Whether the loop may refit effect `id` if it is already on (see
    /// [`crate::candidates::refit_candidate`]); by default every refittable one.
    fn can_refit(&self, _id: EffectId) -> bool {
        true
    }
}

/// Sums of squared residuals per channel over one subset of samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Fold {
    pub ssr: Vec<f64>,
    pub count: Vec<usize>,
    /// Squared noise floor per channel, added to the mean square residual.
    pub floor2: Vec<f64>,
}

impl Fold {
    /// Gaussian negative log-likelihood (up to constants) with one unknown
    /// variance per channel: sum over channels of n ln(SSR / n + floor^2).
    /// The floor keeps a channel that is matched to within its resolution
    /// (a quantized, noise-free encoder) from dominating the likelihood.
    pub fn cost(&self) -> f64 {
        self.ssr
            .iter()
            .zip(&self.count)
            .zip(&self.floor2)
            .map(|((s, &n), f2)| if n == 0 { 0.0 } else { n as f64 * (s / n as f64 + f2 + 1e-300).ln() })
            .sum()
    }

    /// Total samples over channels.
    pub fn samples(&self) -> usize {
        self.count.iter().sum()
    }

    /// The fold of both folds' samples.
    pub fn merged(&self, other: &Fold) -> Fold {
        Fold {
            ssr: self.ssr.iter().zip(&other.ssr).map(|(a, b)| a + b).collect(),
            count: self.count.iter().zip(&other.count).map(|(a, b)| a + b).collect(),
            floor2: self.floor2.clone(),
        }
    }
}

/// A profile's fit to an experiment: the fitting fold and the held-out fold
/// (the same as the fitting fold when the experiment does not split).
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    pub fit: Fold,
    pub test: Fold,
    /// Whether the experiment splits its samples (else `test` repeats `fit`).
    pub split: bool,
}

impl Score {
    /// The worst possible score: for profiles that do not compile.
    pub fn invalid(channels: usize) -> Score {
        let f = Fold { ssr: vec![f64::INFINITY; channels], count: vec![1; channels], floor2: vec![0.0; channels] };
        Score { fit: f.clone(), test: f, split: false }
    }

    /// All samples, both folds.
    pub fn all(&self) -> Fold {
        if self.split {
            self.fit.merged(&self.test)
        } else {
            self.fit.clone()
        }
    }
}

/// Scores a profile on an experiment.
pub fn score(exp: &dyn Experiment, profile: &Profile) -> Score {
    let names = exp.channel_names();
    let Some(res) = exp.residuals(profile) else { return Score::invalid(names.len()) };
    let held = exp.held_out();
    let split = held.iter().any(|h| *h);
    let floor2 = exp.floors().iter().map(|f| f * f).collect();
    let mut fit = Fold { ssr: vec![0.0; res.len()], count: vec![0; res.len()], floor2 };
    let mut test = fit.clone();
    for (c, r) in res.iter().enumerate() {
        for (i, e) in r.iter().enumerate() {
            if !e.is_finite() {
                if e.is_nan() {
                    continue;
                }
                // A diverged prediction: infinitely bad.
                fit.ssr[c] = f64::INFINITY;
                test.ssr[c] = f64::INFINITY;
                continue;
            }
            let fold = if split && held[i] { &mut test } else { &mut fit };
            fold.ssr[c] += e * e;
            fold.count[c] += 1;
        }
    }
    if !split {
        test = fit.clone();
    }
    Score { fit, test, split }
}

/// The gap of one channel: RMS of the residual, and that RMS over the
/// spread (standard deviation) of the measured channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChannelGap {
    pub rms: f64,
    pub normalized: f64,
}

/// The gap per channel, in channel order, with the channel names.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gap {
    pub channels: Vec<(String, ChannelGap)>,
}

impl Gap {
    /// One number for the whole gap: the RMS over channels of the normalized gaps.
    pub fn total(&self) -> f64 {
        let n = self.channels.len().max(1) as f64;
        (self.channels.iter().map(|(_, g)| g.normalized * g.normalized).sum::<f64>() / n).sqrt()
    }

    /// The gap of a named channel.
    pub fn channel(&self, name: &str) -> Option<ChannelGap> {
        self.channels.iter().find(|(n, _)| n == name).map(|(_, g)| *g)
    }
}

/// Measures the gap of a profile over all samples.
pub fn gap(exp: &dyn Experiment, profile: &Profile) -> Gap {
    let names = exp.channel_names();
    let measured = exp.measured();
    let res = exp.gap_residuals(profile).unwrap_or_else(|| vec![vec![f64::INFINITY]; names.len()]);
    let channels = names
        .iter()
        .zip(res.iter().zip(&measured))
        .map(|(name, (r, m))| {
            let rms = rms(r);
            let spread = spread(name, m);
            (name.to_string(), ChannelGap { rms, normalized: if spread > 0.0 { rms / spread } else { rms } })
        })
        .collect();
    Gap { channels }
}

/// The gap's floor: what a model that predicts the data exactly would
/// leave, per channel in the gap's own terms (RMS, and over the measured
/// spread), from [`Experiment::gap_floors`].
///
/// Why: on a closed-loop log the true model's own gap is well above half
/// the nominal gap (the angle noise is most of both), so "the gap halves"
/// cannot tell a found effect from a missed one; the excess over the floor
/// can.
pub fn floor_gap(exp: &dyn Experiment) -> Gap {
    let names = exp.channel_names();
    let measured = exp.measured();
    let channels = names
        .iter()
        .zip(exp.gap_floors().iter().zip(&measured))
        .map(|(name, (f, m))| {
            let spread = spread(name, m);
            (name.to_string(), ChannelGap { rms: *f, normalized: if spread > 0.0 { f / spread } else { *f } })
        })
        .collect();
    Gap { channels }
}

/// RMS over the non-NaN entries.
pub fn rms(v: &[f64]) -> f64 {
    let (s, n) = v.iter().filter(|e| !e.is_nan()).fold((0.0, 0usize), |(s, n), e| (s + e * e, n + 1));
    if n == 0 {
        0.0
    } else {
        (s / n as f64).sqrt()
    }
}

/// Standard deviation of a measured channel; angles about their circular mean.
fn spread(name: &str, m: &[f64]) -> f64 {
    if m.is_empty() {
        return 0.0;
    }
    let angle = name.contains("theta");
    let mean = if angle {
        let (s, c) = m.iter().fold((0.0, 0.0), |(s, c), a| (s + a.sin(), c + a.cos()));
        s.atan2(c)
    } else {
        m.iter().sum::<f64>() / m.len() as f64
    };
    let dev = |a: f64| if angle { env_core::sensors::wrap_angle(a - mean) } else { a - mean };
    (m.iter().map(|a| dev(*a).powi(2)).sum::<f64>() / m.len() as f64).sqrt()
}

/// Noise of a measured channel from its second differences (robust: the
/// median absolute deviation, so motion and steps do not count as noise).
pub fn noise_sigma(v: &[f64], angle: bool) -> f64 {
    if v.len() < 3 {
        return 0.0;
    }
    let mut d2: Vec<f64> = v
        .windows(3)
        .map(|w| {
            let (a, b) = if angle {
                (env_core::sensors::wrap_angle(w[2] - w[1]), env_core::sensors::wrap_angle(w[1] - w[0]))
            } else {
                (w[2] - w[1], w[1] - w[0])
            };
            (a - b).abs()
        })
        .collect();
    d2.sort_by(|a, b| a.total_cmp(b));
    // A white sequence's second difference has variance 6 sigma^2.
    1.4826 * d2[d2.len() / 2] / 6f64.sqrt()
}
