//! Replaying a measured log through the simulator.
//!
//! Open-loop runs are replayed as one free run from the first measured state:
//! the cart on its rail is stable, so the whole-run error is what a user of
//! the simulator would see. A closed-loop balancing log cannot be replayed
//! that way (a free run of the upright pendulum diverges within a second
//! whatever the model), so it is cut into short segments, each started from
//! the measured state with the command history of the log (multiple
//! shooting): the k-step-ahead prediction error.
//!
//! The segments themselves are [`crate::segment`]'s; this module is the
//! experiment built on them: which segments a log is cut into, their starts
//! fitted ([`crate::refine`]), and the held-out split.

use env_core::sensors::wrap_angle;
use env_core::{EffectId, Model, Profile};
use rayon::prelude::*;

use crate::data::Log;
use crate::experiment::{noise_sigma, rms, Experiment};
use crate::optimize::{minimize_joint, Range1, Scale};
use crate::refine::{refine_group, refine_segment, Anchor, RefinedSegment, SegmentJob};
use crate::segment::{estimate_state, predict_segments_from, replay_model, MeasuredStart, Prediction, REST_HALF_WIDTH};

/// How a log is replayed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplayMode {
    /// One simulation from the first measured state to the end.
    Free,
    /// Segments of `horizon` samples, each from the measured state at its start.
    Shooting { horizon: usize },
}

impl ReplayMode {
    /// Free for open-loop runs, shooting for balancing logs: a log whose angle
    /// stays mostly near upright (median |theta| < pi/2) is taken as balancing.
    pub fn auto(log: &Log, horizon: usize) -> ReplayMode {
        let mut a: Vec<f64> = log.theta_rad.iter().map(|t| wrap_angle(*t).abs()).collect();
        a.sort_by(|x, y| x.total_cmp(y));
        if a[a.len() / 2] < std::f64::consts::FRAC_PI_2 {
            ReplayMode::Shooting { horizon }
        } else {
            ReplayMode::Free
        }
    }

    pub fn describe(&self) -> String {
        match self {
            ReplayMode::Free => "free run from the first measured state".into(),
            ReplayMode::Shooting { horizon } => format!("{horizon}-step-ahead predictions, each segment's start fitted (multiple shooting)"),
        }
    }
}

/// The restart points of a replay mode.
fn mode_starts(log: &Log, mode: ReplayMode) -> Vec<usize> {
    match mode {
        ReplayMode::Free => vec![0],
        ReplayMode::Shooting { horizon } => (0..log.len()).step_by(horizon.max(2)).collect(),
    }
}

/// Samples the start state is fitted over: 0.5 s at 200 Hz, a third of
/// the hanging pendulum's period, long enough to average the angle noise
/// and short enough that a missing effect has not yet bent the trajectory.
pub const START_FIT_SAMPLES: usize = 100;

/// The state at sample 0, fitted: the start of a free run of `model` that
/// best matches the first `samples` measurements (angle residuals wrapped,
/// so the +-pi seam of a hanging pendulum costs nothing).
///
/// Why: the local quadratic fit at sample 0 is one-sided, and its slope
/// there carries several times the noise of a centred fit (about 0.1 rad/s
/// on the rig's angle). An undamped hanging pendulum keeps that spurious
/// swing for the whole free run, so the gap of clean data varied 16x
/// between noise seeds. The cart's velocity stays zero if its encoder
/// does not move.
pub fn fit_start(model: &Model, log: &Log, samples: usize) -> MeasuredStart {
    let guess = estimate_state(model, log, 0);
    let g = [guess.x_m, guess.x_dot_m_s, wrap_angle(guess.theta_rad + model.sensors.angle_offset_rad), guess.theta_dot_rad_s];
    let k = samples.min(log.len());
    let cart_rests = log.x_m[..k.min(REST_HALF_WIDTH + 1)].iter().all(|v| *v == log.x_m[0]);
    let sigma_x = model.sensors.encoder_m_per_count.max(1e-6);
    let sigma_th = noise_sigma(&log.theta_rad[..k], true).max(1e-4);
    let build = |v: &[f64]| -> MeasuredStart {
        if cart_rests {
            [g[0], 0.0, v[0], v[1]]
        } else {
            [v[2], v[3], v[0], v[1]]
        }
    };
    let cost = |v: &[f64]| -> f64 {
        let p = predict_segments_from(model, &log_head(log, k), &[0], Some(build(v)));
        let ex: f64 = p.x_m.iter().zip(&log.x_m).map(|(a, b)| ((a - b) / sigma_x).powi(2)).sum();
        let et: f64 = p.theta_rad.iter().zip(&log.theta_rad).map(|(a, b)| (wrap_angle(a - b) / sigma_th).powi(2)).sum();
        ex + et
    };
    let r = |c: f64, h: f64| Range1 { low: c - h, high: c + h, scale: Scale::Linear };
    let mut ranges = vec![r(g[2], 0.05), r(g[3], 1.0)];
    let mut start = vec![g[2], g[3]];
    if !cart_rests {
        ranges.extend([r(g[0], 0.005), r(g[1], 0.2)]);
        start.extend([g[0], g[1]]);
    }
    let (best, _) = minimize_joint(&cost, &ranges, &start, 200);
    let mut m = build(&best);
    m[2] = wrap_angle(m[2]);
    m
}

/// `start` refined for `model` by two Gauss-Newton steps on the same
/// residuals as [`fit_start`] (finite-difference Jacobian): the start is a
/// nuisance parameter of every model, and one fitted with the nominal model
/// absorbs that model's error (a pendulum reading 0.02 rad off its rest
/// would start swinging in a model without the offset). Cheap: 3 (cart at
/// rest) or 5 short runs per step.
pub fn refine_start(model: &Model, log: &Log, start: MeasuredStart, samples: usize) -> MeasuredStart {
    let k = samples.min(log.len());
    let sigmas = [model.sensors.encoder_m_per_count.max(1e-6), noise_sigma(&log.theta_rad[..k], true).max(1e-4)];
    refine_segment(model, log, 0, k, start, 2, sigmas, None).start
}

/// The first `k` rows of a log (for short fits).
fn log_head(log: &Log, k: usize) -> Log {
    let cut = |v: &Vec<f64>| v[..k].to_vec();
    Log {
        t_s: cut(&log.t_s),
        u: cut(&log.u),
        x_m: cut(&log.x_m),
        theta_rad: cut(&log.theta_rad),
        x_dot_m_s: log.x_dot_m_s.as_ref().map(cut),
        theta_dot_rad_s: log.theta_dot_rad_s.as_ref().map(cut),
        ..Log::default()
    }
}

/// Restart points for fitting a free-run log: about every `every` samples,
/// at the first sample after that where the cart is at rest.
pub fn rest_starts(log: &Log, every: usize) -> Vec<usize> {
    let n = log.len();
    let mut starts = vec![0];
    let mut k = every;
    while k + REST_HALF_WIDTH < n {
        let found = (k.max(REST_HALF_WIDTH)..(k + every).min(n - REST_HALF_WIDTH))
            .find(|&i| log.x_m[i - REST_HALF_WIDTH..=i + REST_HALF_WIDTH].iter().all(|v| *v == log.x_m[i]));
        match found {
            Some(i) if i + every / 2 < n => {
                starts.push(i);
                k = i + every;
            }
            _ => k += every,
        }
    }
    starts
}

/// A measured log as an [`Experiment`]: channels x and theta.
///
/// The gap is measured in `mode`. Fitting and selection use independent
/// trajectories for held-out data: a free-run log is refitted as free runs
/// restarted from the measured state about every [`FREE_SEGMENT_S`], each
/// at a moment the cart is at rest, alternate segments held out, so a parameter that only nudges one long trajectory's
/// phase (stick-slip and an undamped pendulum make that trajectory
/// sensitive) gains nothing on the others. A shooting log holds out
/// alternating windows of [`HOLDOUT_WINDOW_S`].
pub struct TimeSeries {
    pub log: Log,
    pub mode: ReplayMode,
    /// Restart points of the fitting replay: `mode`'s, or restarts at rest
    /// about every [`FREE_SEGMENT_S`] for a free run.
    pub fit_starts: Vec<usize>,
    /// Held-out flags per sample.
    held: Vec<bool>,
    pendulum: bool,
    actuation: env_core::Actuation,
    max_abs_u: f64,
    floors: Vec<f64>,
    /// The gap's floor per channel ([`Experiment::gap_floors`]).
    gap_floors: Vec<f64>,
    /// The state at sample 0, fitted once with the nominal model
    /// ([`fit_start`]); each replayed model refines it ([`refine_start`]).
    pub start0: Option<MeasuredStart>,
    /// Samples the start state is fitted over.
    pub start_samples: usize,
    /// A shooting replay's segments, with their starts' anchors.
    pub segments: Option<Segments>,
}

/// The segments of a shooting replay (k-step-ahead predictions of a closed
/// loop), with each start's [`Anchor`] in the measurements.
///
/// Why: the start of a segment taken from the local fit carries a velocity
/// error of a few mrad/s, and the upright pendulum grows it about 2.4x over
/// 0.2 s: the true model's gap was ~9x the angle noise (0.33 normalized).
/// Fitting each start (4 nuisance parameters against 78 readings and the
/// anchor) brings the true model to the noise floor. Every model fits the
/// starts itself, from the anchors, by up to [`SEGMENT_REFINE_ITERATIONS`]
/// Gauss-Newton steps (about 2 on the rig's logs): starts fitted by the
/// nominal model absorb part of a missing effect (Coulomb friction sticks
/// a cart the nominal model keeps sliding), and starting other models from
/// them left the true model's gap at 3x its floor. The nominal fit only
/// finds the disturbed segments.
#[derive(Debug, Clone, PartialEq)]
pub struct Segments {
    /// First sample of each segment (the last one ends at the log's end).
    pub starts: Vec<usize>,
    /// What the measurements say about each segment's start.
    pub anchors: Vec<Anchor>,
    /// Segments left out of every comparison: a tap or another disturbance
    /// no model predicts (see [`DISTURBED_FACTOR`]).
    pub disturbed: Vec<bool>,
    /// Residual scales of x (m) and theta (rad) in the start fits.
    pub sigmas: [f64; 2],
}

/// Where each segment of `starts` ends: at the next start, the last at `n`.
fn segment_ends(starts: &[usize], n: usize) -> Vec<usize> {
    starts.iter().skip(1).copied().chain(std::iter::once(n)).collect()
}

/// Gauss-Newton steps (at most) fitting each segment's start for a model;
/// the loop stops once a step gains < 0.1 %. With rounded predictions the
/// fits crept and a cap of 3 biased the fitted values (an angle offset of
/// 0.02 rad as 0.016); unrounded, a fit from its anchor converges in 1-3.
pub const SEGMENT_REFINE_ITERATIONS: usize = 8;
/// A segment whose nominal angle residual (fitted start) exceeds this many
/// times the median segment's is disturbed: a tap on the pendulum changes
/// its velocity inside the segment, which no start can absorb (the true
/// model's tapped segments measured 6-14x the median, the others 0.7-2x).
pub const DISTURBED_FACTOR: f64 = 4.0;

/// Every segment's start fitted for `model` from its anchor, four
/// segments to a group ([`refine_group`]), the groups in parallel.
fn fit_segments(model: &Model, log: &Log, starts: &[usize], ends: &[usize], anchors: &[Anchor], sigmas: [f64; 2]) -> Vec<RefinedSegment> {
    let jobs: Vec<SegmentJob> =
        starts.iter().zip(ends).zip(anchors).map(|((&start, &end), a)| SegmentJob { start, end, s0: a.at, anchor: Some(*a) }).collect();
    jobs.par_chunks(4).flat_map_iter(|group| refine_group(model, log, group, SEGMENT_REFINE_ITERATIONS, sigmas)).collect()
}

impl Segments {
    /// Fits every segment's start with the nominal `model` and marks the disturbed ones.
    fn fit(model: &Model, log: &Log, horizon: usize, sigmas: [f64; 2]) -> Segments {
        let n = log.len();
        let starts: Vec<usize> = (0..n).step_by(horizon.max(2)).filter(|s| n - s >= 2).collect();
        let ends = segment_ends(&starts, n);
        let period_s = log.period_s();
        let anchors: Vec<Anchor> = starts.par_iter().map(|&s| Anchor::at_sample(model, log, s, sigmas, period_s)).collect();
        let fitted = fit_segments(model, log, &starts, &ends, &anchors, sigmas);
        let theta_rms: Vec<f64> = fitted
            .iter()
            .zip(&starts)
            .map(|(f, &s)| {
                let r: Vec<f64> = f.theta_rad.iter().enumerate().skip(1).map(|(k, t)| wrap_angle(t - log.theta_rad[s + k])).collect();
                rms(&r)
            })
            .collect();
        let mut sorted = theta_rms.clone();
        sorted.sort_by(|a, b| a.total_cmp(b));
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
        let disturbed = theta_rms.iter().map(|r| !(r.is_finite()) || *r > DISTURBED_FACTOR * median.max(sigmas[1])).collect();
        Segments { anchors, starts, disturbed, sigmas }
    }

    /// `model`'s prediction, each segment's start fitted for `model` from its anchor.
    fn predict(&self, model: &Model, log: &Log) -> Prediction {
        let n = log.len();
        let ends = segment_ends(&self.starts, n);
        let pieces = fit_segments(model, log, &self.starts, &ends, &self.anchors, self.sigmas);
        let mut p = Prediction { x_m: vec![0.0; n], theta_rad: vec![0.0; n], restart: vec![false; n] };
        for ((&s, &e), (piece, &bad)) in self.starts.iter().zip(&ends).zip(pieces.iter().zip(&self.disturbed)) {
            p.x_m[s..e].copy_from_slice(&piece.x_m);
            p.theta_rad[s..e].copy_from_slice(&piece.theta_rad);
            // A disturbed segment is not compared: marked like a restart.
            p.restart[s..e].iter_mut().enumerate().for_each(|(k, r)| *r = k == 0 || bad);
        }
        p
    }

    /// How many segments are left out as disturbed.
    pub fn disturbed_count(&self) -> usize {
        self.disturbed.iter().filter(|d| **d).count()
    }
}

/// Length of the alternating fit / held-out windows of a shooting replay, s.
pub const HOLDOUT_WINDOW_S: f64 = 2.0;
/// Length of the restarted free-run segments used to fit a free-run log, s.
pub const FREE_SEGMENT_S: f64 = 5.0;

impl TimeSeries {
    pub fn new(log: Log, mode: ReplayMode, nominal: &Profile) -> TimeSeries {
        let ts = log.period_s().max(1e-9);
        let (fit_starts, held) = match mode {
            ReplayMode::Free => {
                let starts = rest_starts(&log, ((FREE_SEGMENT_S / ts).round() as usize).max(2));
                // Alternate segments are held out.
                let mut held = vec![false; log.len()];
                for (k, w) in starts.windows(2).chain(std::iter::once(&[*starts.last().unwrap(), log.len()][..])).enumerate() {
                    held[w[0]..w[1]].iter_mut().for_each(|h| *h = k % 2 == 1);
                }
                (starts, held)
            }
            ReplayMode::Shooting { horizon } => {
                let w = ((HOLDOUT_WINDOW_S / ts).round() as usize).max(1);
                ((0..log.len()).step_by(horizon.max(2)).collect(), (0..log.len()).map(|i| (i / w) % 2 == 1).collect())
            }
        };
        let max_abs_u = log.u.iter().fold(0.0f64, |m, u| m.max(u.abs()));
        // One encoder count for x (a noise-free encoder still reads one count
        // either side); for theta the measured noise, at least two ADC steps.
        let sensors = Model::from_profile(nominal).map(|m| m.sensors).ok();
        let count_m = sensors.map_or(0.0, |s| s.encoder_m_per_count);
        let lsb_rad = sensors.map_or(0.0, |s| s.adc_lsb_v * s.pot_rad_per_v);
        let floors = vec![
            noise_sigma(&log.x_m, false).max(count_m),
            noise_sigma(&log.theta_rad, true).max(2.0 * lsb_rad),
        ];
        // An exact prediction of a quantized reading misses it by its
        // rounding, uniform over a count: count / sqrt 12, with the
        // profile's position noise; the angle's floor is its measured noise.
        let noise_x = nominal.params::<env_core::effects::kinds::SensorNoise>().noise_x_m;
        let gap_floors = vec![(count_m * count_m / 12.0 + noise_x * noise_x).sqrt(), floors[1]];
        let head = match mode {
            ReplayMode::Free => START_FIT_SAMPLES,
            ReplayMode::Shooting { horizon } => horizon.min(START_FIT_SAMPLES),
        };
        let nominal_model = replay_model(nominal);
        let (start0, segments) = match mode {
            ReplayMode::Free => (nominal_model.map(|m| fit_start(&m, &log, head)), None),
            ReplayMode::Shooting { horizon } => {
                let sigmas = [count_m.max(1e-6) / 12f64.sqrt(), floors[1]];
                (None, nominal_model.map(|m| Segments::fit(&m, &log, horizon, sigmas)))
            }
        };
        TimeSeries {
            segments,
            start0,
            start_samples: head,
            floors,
            gap_floors,
            log,
            mode,
            fit_starts,
            held,
            pendulum: nominal.rig_constants().pendulum_mass_kg > 0.0,
            actuation: nominal.actuation,
            max_abs_u,
        }
    }

    /// Residuals of an already compiled model, replayed in the gap's mode.
    pub fn residuals_of(&self, model: &Model) -> (Prediction, Vec<Vec<f64>>) {
        if let Some(seg) = &self.segments {
            return self.residuals_of_prediction(seg.predict(model, &self.log));
        }
        let s0 = self.start_for(model);
        self.residuals_of_prediction(predict_segments_from(model, &self.log, &mode_starts(&self.log, self.mode), s0))
    }

    /// The replay as the report states it: the mode, and for a shooting
    /// replay how many segments were left out as disturbed.
    pub fn describe(&self) -> String {
        match &self.segments {
            Some(seg) => format!(
                "{}; {} of {} segments left out as disturbed (a tap or another jump no model predicts)",
                self.mode.describe(),
                seg.disturbed_count(),
                seg.starts.len()
            ),
            None => self.mode.describe(),
        }
    }

    /// The start state for `model`: the nominal fit, refined for it.
    pub fn start_for(&self, model: &Model) -> Option<MeasuredStart> {
        self.start0.map(|s| refine_start(model, &self.log, s, self.start_samples))
    }

    /// Residuals, NaN (not compared) at restarts and at rows filled for
    /// lost samples: those are not measurements.
    fn residuals_of_prediction(&self, p: Prediction) -> (Prediction, Vec<Vec<f64>>) {
        let skip = |i: usize| p.restart[i] || self.log.is_filled(i);
        let rx = (0..p.x_m.len()).map(|i| if skip(i) { f64::NAN } else { p.x_m[i] - self.log.x_m[i] }).collect();
        let rt = (0..p.theta_rad.len()).map(|i| if skip(i) { f64::NAN } else { wrap_angle(p.theta_rad[i] - self.log.theta_rad[i]) }).collect();
        (p, vec![rx, rt])
    }
}

impl Experiment for TimeSeries {
    fn channel_names(&self) -> Vec<&'static str> {
        vec!["x_m", "theta_rad"]
    }

    fn measured(&self) -> Vec<Vec<f64>> {
        vec![self.log.x_m.clone(), self.log.theta_rad.clone()]
    }

    fn residuals(&self, profile: &Profile) -> Option<Vec<Vec<f64>>> {
        let model = replay_model(profile)?;
        if self.segments.is_some() {
            return Some(self.residuals_of(&model).1);
        }
        let s0 = self.start_for(&model);
        Some(self.residuals_of_prediction(predict_segments_from(&model, &self.log, &self.fit_starts, s0)).1)
    }

    fn gap_residuals(&self, profile: &Profile) -> Option<Vec<Vec<f64>>> {
        let model = replay_model(profile)?;
        Some(self.residuals_of(&model).1)
    }

    fn held_out(&self) -> Vec<bool> {
        self.held.clone()
    }

    /// 10 % for a free run; 3 % for k-step-ahead predictions of a closed
    /// loop. Each segment's start is fitted, so the true model's residual
    /// sits at the angle noise and the largest gain of a wrong candidate on
    /// clean balancing logs is about 0.5 % (it was 15 % with starts from the
    /// local fit, when the limit was 20 %); a hidden effect's held-out gain
    /// is smaller than in a free run, because balancing keeps the signals
    /// small (a one-sample delay missing from the model: 4.9 %).
    fn default_min_gain(&self) -> f64 {
        match self.mode {
            ReplayMode::Free => 0.10,
            ReplayMode::Shooting { .. } => 0.03,
        }
    }

    fn floors(&self) -> Vec<f64> {
        self.floors.clone()
    }

    fn gap_floors(&self) -> Vec<f64> {
        self.gap_floors.clone()
    }

    /// For k-step-ahead predictions: each 0.2 s segment starts from its
    /// own fitted state, so a parameter bends hundreds of short predictions
    /// a little each, and no single stick-slip event decides the cost.
    fn wide_valleys(&self) -> bool {
        matches!(self.mode, ReplayMode::Shooting { .. })
    }

    fn why_not_identifiable(&self, id: EffectId, profile: &Profile) -> Option<String> {
        use EffectId::*;
        let r = |s: &str| Some(s.to_string());
        match id {
            SensorNoise => r("random, not a model error: it sets the noise floor of the gap"),
            EncoderQuantization | AdcQuantization => r("resolution below the noise floor of these channels; take it from the sensor's data sheet"),
            DerivativeFilter => r("acts only on theta_dot, which the gap does not use"),
            SoftLimit => r("acts only beyond the switch position; set it from the rig"),
            Stribeck if !profile.is_on(Stiction) => r("needs stiction in the model first (it shapes the fall from breakaway to Coulomb)"),
            BackEmf if self.actuation != env_core::Actuation::Voltage => r("no effect in current mode (the current loop removes it)"),
            PivotDamping | PivotCoulomb | AngleOffset if !self.pendulum => r("no pendulum in this model"),
            Saturation if self.max_abs_u <= 0.0 => r("no command in the log"),
            DeadZone | Saturation | Delay | AmpLag | MotorInertia | BackEmf if self.actuation == env_core::Actuation::Force => {
                r("force actuation has no amplifier or motor")
            }
            _ => None,
        }
    }
}
