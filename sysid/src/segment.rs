//! Segment primitives: one stretch of a measured log run through a model
//! from a given start, with the log's commands, and the estimate of a
//! state from the measurements around a sample.
//!
//! Why a layer of its own: both the replay of a whole log
//! ([`crate::replay`]) and the fit of a segment's start
//! ([`crate::refine`]) run segments; the experiment that uses the fits sits
//! above both, the runs below.

use env_core::actuator::DelayLine;
use env_core::sensors::{wrap_angle, SensorMemory};
use env_core::sim::{step_env, EnvSlot};
use env_core::{EffectId, Model, Profile, Scenario, State};
use rayon::prelude::*;

use crate::data::Log;

/// Predicted measurements of x and theta for every sample of a log.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    pub x_m: Vec<f64>,
    pub theta_rad: Vec<f64>,
    /// Samples where a segment starts from the measurement (no information).
    pub restart: Vec<bool>,
}

/// Half-width of the local polynomial fit that estimates a state from the
/// measurements, samples: +-6 samples (30 ms) averages the encoder steps and
/// angle noise while the cart's velocity changes little.
pub const STATE_FIT_HALF_WIDTH: usize = 6;

/// Value and slope at sample `i` of a least-squares quadratic through the
/// measured channel around `i` (shifted inside the log at its ends, and twice
/// as long there), unwrapping angles about `v[i]`.
pub fn local_fit(v: &[f64], i: usize, period_s: f64, angle: bool) -> (f64, f64) {
    let w = STATE_FIT_HALF_WIDTH;
    let n = v.len();
    let (a, b) = if i < w {
        (0, (2 * w + i).min(n - 1))
    } else if i + w >= n {
        ((n - 1).saturating_sub(2 * w + (n - 1 - i)), n - 1)
    } else {
        (i - w, i + w)
    };
    let centre = v[i];
    // Normal equations of v = c0 + c1 tau + c2 tau^2, tau in samples.
    let mut m = [[0.0f64; 3]; 3];
    let mut r = [0.0f64; 3];
    for (j, vj) in v.iter().enumerate().take(b + 1).skip(a) {
        let tau = j as f64 - i as f64;
        let d = if angle { wrap_angle(vj - centre) } else { vj - centre };
        let basis = [1.0, tau, tau * tau];
        for p in 0..3 {
            r[p] += basis[p] * d;
            for q in 0..3 {
                m[p][q] += basis[p] * basis[q];
            }
        }
    }
    let c = solve3(m, r).unwrap_or([0.0, 0.0, 0.0]);
    let value = if angle { wrap_angle(centre + c[0]) } else { centre + c[0] };
    (value, c[1] / period_s)
}

/// Solves a 3x3 system by Cramer's rule (the normal equations are tiny and well scaled).
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&m);
    if d.abs() < 1e-12 {
        return None;
    }
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let mut mk = m;
        for row in 0..3 {
            mk[row][k] = r[row];
        }
        *o = det(&mk) / d;
    }
    Some(out)
}

/// The model's estimate of the true state at sample `i` of the log: a local
/// quadratic fit of the measured positions (noise and encoder steps averaged
/// out), with the model's own angle offset taken out of the angle.
pub fn estimate_state(model: &Model, log: &Log, i: usize) -> State {
    let ts = log.period_s();
    let (x, mut xd) = local_fit(&log.x_m, i, ts, false);
    let (th, thd) = local_fit(&log.theta_rad, i, ts, true);
    // A cart whose encoder count does not change around `i` is at rest:
    // stick-slip models need exactly zero for a stuck cart.
    let w = STATE_FIT_HALF_WIDTH.min(i).min(log.len() - 1 - i).max(1);
    let (lo, hi) = (i.saturating_sub(w), (i + w).min(log.len() - 1));
    if log.x_m[lo..=hi].iter().all(|v| *v == log.x_m[i]) {
        xd = 0.0;
    }
    State { x_m: x, x_dot_m_s: xd, theta_rad: wrap_angle(th - model.sensors.angle_offset_rad), theta_dot_rad_s: thd }
}

/// A compiled model with its sensor noise and its quantization removed: a
/// replay predicts the expected measurement. It draws no noise, and it does
/// not round to encoder counts or ADC steps either: a moving cart's rounding
/// error is spread evenly over a count, so the expected reading is the
/// unrounded one (and the x residual's floor, a count over sqrt 12, is that
/// spread). Why: a rounded prediction is a staircase in the start state, so
/// a segment's finite-difference Jacobian saw mostly zeros and its
/// Gauss-Newton fit crept along for all its steps (7 of 8 on average, most
/// of a balancing diagnosis's time; 2 now).
pub fn replay_model(profile: &Profile) -> Option<Model> {
    let mut p = profile.clone();
    p.set_on(EffectId::SensorNoise, false);
    p.set_on(EffectId::EncoderQuantization, false);
    p.set_on(EffectId::AdcQuantization, false);
    Model::from_profile(&p).ok()
}

/// A start state in the measurement's frame: x (m), x_dot (m/s), theta as
/// the sensor reads it (rad, angle offset included), theta_dot (rad/s).
/// Kept in that frame so that a candidate angle offset still applies.
pub type MeasuredStart = [f64; 4];

/// The model's state for a start given in the measurement's frame.
fn state_from_measured(model: &Model, m: MeasuredStart) -> State {
    State { x_m: m[0], x_dot_m_s: m[1], theta_rad: wrap_angle(m[2] - model.sensors.angle_offset_rad), theta_dot_rad_s: m[3] }
}

/// The scenario of a replayed segment: no kicks, the start set by hand.
fn segment_scenario() -> Scenario {
    Scenario { initial: env_core::InitialState::fixed([0.0; 4]), kicks: vec![] }
}

/// The env of a segment of the log at sample `start`, before its first
/// step: the commands already in flight, the amplifier's output, the
/// sensors' memory, and the state `s0` (or the local estimate from the
/// measurements).
fn segment_env(model: &Model, log: &Log, start: usize, s0: Option<MeasuredStart>) -> (EnvSlot, State) {
    let mut slot = EnvSlot::new(*model, 0);
    let mut line = DelayLine::filled(0.0);
    let delay = model.amp.command_delay_samples;
    for k in start.saturating_sub(9)..start {
        line.push(log.u[k], delay);
    }
    slot.command_line = line;
    if start > 0 {
        let in_flight = log.u[(start - 1).saturating_sub(delay)];
        slot.amp_state = model.amp.shape(in_flight);
    }
    let s = s0.map_or_else(|| estimate_state(model, log, start), |m| state_from_measured(model, m));
    let th0 = log.theta_rad[start];
    slot.sensor_memory = SensorMemory { prev_x_m: log.x_m[start], prev_theta_rad: th0, theta_dot_filtered: s.theta_dot_rad_s };
    slot.measurement_line = DelayLine::filled([log.x_m[start], s.x_dot_m_s, th0, s.theta_dot_rad_s]);
    (slot, s)
}

/// Simulates samples `start..end` of the log from the state at `start`
/// (`s0`, or the local estimate from the measurements), writing predicted
/// measurements into `x`, `theta` (indexed from `start`).
fn run_segment(model: &Model, log: &Log, start: usize, end: usize, s0: Option<MeasuredStart>, x: &mut [f64], theta: &mut [f64]) {
    let scenario = segment_scenario();
    let (mut slot, mut s) = segment_env(model, log, start, s0);
    x[0] = log.x_m[start];
    theta[0] = log.theta_rad[start];
    for i in start..end - 1 {
        let obs = step_env(&mut slot, &mut s, log.u[i], &scenario);
        x[i + 1 - start] = obs[0];
        theta[i + 1 - start] = obs[2];
    }
}

/// [`predict_segment`] from four starts at once: the same bits, in the four lanes
/// of [`env_core::lanes::step_four`] where they cover `model` (one by one
/// where not). Why: a Gauss-Newton step's Jacobian is up to four runs of
/// one model over one segment, and those runs are most of a diagnosis.
pub fn segments4(model: &Model, log: &Log, start: usize, end: usize, s0: [MeasuredStart; 4]) -> [(Vec<f64>, Vec<f64>); 4] {
    segments_in_lanes(model, log, s0.map(|m| (start, m)), end - start)
}

/// Four runs of `len` samples, each from its own (first sample, start
/// state), in lanes where they cover `model` (one by one where not): the
/// same bits as [`predict_segment`] for each. Why: the base and line-search runs of
/// four segments' fits go side by side ([`crate::refine::refine_group`]).
pub fn segments_in_lanes(model: &Model, log: &Log, runs: [(usize, MeasuredStart); 4], len: usize) -> [(Vec<f64>, Vec<f64>); 4] {
    if !env_core::lanes::covers(model) {
        return runs.map(|(start, m)| predict_segment(model, log, start, start + len, m));
    }
    let scenario = segment_scenario();
    let mut envs = runs.map(|(start, m)| segment_env(model, log, start, Some(m)));
    let mut out = runs.map(|(start, _)| (vec![log.x_m[start]; len], vec![log.theta_rad[start]; len]));
    for k in 0..len - 1 {
        let [a, b, c, d] = &mut envs;
        let (slots, states) = ([&mut a.0, &mut b.0, &mut c.0, &mut d.0], [&mut a.1, &mut b.1, &mut c.1, &mut d.1]);
        let readings = env_core::lanes::step_four(slots, states, runs.map(|(start, _)| log.u[start + k]), &scenario);
        for (o, r) in out.iter_mut().zip(readings) {
            (o.0[k + 1], o.1[k + 1]) = (r[0], r[2]);
        }
    }
    out
}

/// Predicted measurements (x, theta) of samples `start..end` from the start `s0`.
pub fn predict_segment(model: &Model, log: &Log, start: usize, end: usize, s0: MeasuredStart) -> (Vec<f64>, Vec<f64>) {
    let (mut x, mut th) = (vec![0.0; end - start], vec![0.0; end - start]);
    run_segment(model, log, start, end, Some(s0), &mut x, &mut th);
    (x, th)
}

/// [`estimate_state`] in the measurement's frame.
pub fn local_start(model: &Model, log: &Log, i: usize) -> MeasuredStart {
    let s = estimate_state(model, log, i);
    [s.x_m, s.x_dot_m_s, wrap_angle(s.theta_rad + model.sensors.angle_offset_rad), s.theta_dot_rad_s]
}

/// Predicts the log as independent runs, each from the measured state at
/// one of `starts` (ascending, the first 0) to the next start, with the
/// state at sample 0 given (`start0`, see [`crate::replay::fit_start`])
/// rather than estimated locally.
pub fn predict_segments_from(model: &Model, log: &Log, starts: &[usize], start0: Option<MeasuredStart>) -> Prediction {
    predict_segments_with(model, log, starts, |s| if s == 0 { start0 } else { None })
}

/// Like [`predict_segments_from`], with each segment's start state given by
/// `start_at(sample)` (`None`: the local estimate from the measurements).
pub fn predict_segments_with(model: &Model, log: &Log, starts: &[usize], start_at: impl Fn(usize) -> Option<MeasuredStart> + Sync) -> Prediction {
    let n = log.len();
    let mut x = vec![0.0; n];
    let mut theta = vec![0.0; n];
    let mut restart = vec![false; n];
    let mut pieces = Vec::with_capacity(starts.len());
    let (mut xr, mut tr) = (&mut x[..], &mut theta[..]);
    for (k, &s) in starts.iter().enumerate() {
        let end = starts.get(k + 1).copied().unwrap_or(n);
        let (xa, xb) = std::mem::take(&mut xr).split_at_mut(end - s);
        let (ta, tb) = std::mem::take(&mut tr).split_at_mut(end - s);
        pieces.push((s, xa, ta));
        (xr, tr) = (xb, tb);
        restart[s] = true;
    }
    pieces.into_par_iter().for_each(|(s, xs, ts)| {
        let end = s + xs.len();
        run_segment(model, log, s, end, start_at(s), xs, ts);
    });
    Prediction { x_m: x, theta_rad: theta, restart }
}

/// Samples either side of a restart at which the encoder must not move:
/// a restart from a cart at rest knows its velocity (zero) and its stick state.
pub const REST_HALF_WIDTH: usize = 10;
