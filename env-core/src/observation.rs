//! What a policy sees: one observation row per control period, computed the
//! same way in simulation and on the rig.
//!
//! The rig's raw measurement chain (encoder x, x_dot by count difference,
//! potentiometer theta, filtered theta_dot, one-sample delays, quantization,
//! noise) is hard to learn from: the velocities are noisy and late, and a
//! policy that sees one reading cannot undo that. An [`Observer`] turns the
//! stream of measured readings and sent commands into something a learner
//! can use:
//!
//! - [`ObsKind::Measured`]: the reading itself (the default, unchanged);
//! - [`ObsKind::State`]: the true state (simulation only: the batch passes
//!   the true state as the reading);
//! - [`ObsKind::History`]: the last `k` readings and the last `k` commands
//!   sent, so the policy can do its own filtering and see the command still
//!   in flight through the one-period delay;
//! - [`ObsKind::Estimate`]: the state estimate of an extended Kalman filter
//!   on the nonlinear rigid-body model ([`crate::estimator`]).
//!
//! The observer is fed only what the rig also has (the measured reading and
//! the command sent, clipped to the amplifier range), so the rig adapter
//! runs the very same code on hardware readings and gets exactly what the
//! simulator produced. It allocates at construction only, not per step.

use std::f64::consts::PI;

use crate::error::ConfigError;
use crate::estimator::Estimator;
use crate::model::Model;

/// Bound of the cart position entries, m (the rail's hard stops are at +-0.77 m).
pub const X_BOUND_M: f64 = 1.0;
/// Bound of the cart velocity entries, m/s.
pub const X_DOT_BOUND_M_S: f64 = 10.0;
/// Bound of the angle entries (raw layout), rad.
pub const THETA_BOUND_RAD: f64 = PI;
/// Bound of the angular velocity entries, rad/s.
pub const THETA_DOT_BOUND_RAD_S: f64 = 50.0;
/// Bound of the normalized command entries of a history.
pub const COMMAND_BOUND: f64 = 1.0;
/// Longest history a [`ObsKind::History`] may hold, periods.
pub const MAX_HISTORY_LENGTH: usize = 1000;

/// Which observation a policy gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObsKind {
    /// The measured reading.
    Measured,
    /// The true state (the caller passes it as the reading).
    State,
    /// The last `k` readings, newest first, then the last `k` commands sent
    /// (normalized by the command limit), newest first.
    History { k: usize },
    /// The extended Kalman filter's estimate of the state.
    Estimate,
}

impl ObsKind {
    /// The kind named `name` ("measured", "state", "history", "estimate");
    /// `history_length` is used by "history" only, and checked there.
    pub fn parse(name: &str, history_length: usize) -> Result<ObsKind, ConfigError> {
        match name {
            "measured" => Ok(ObsKind::Measured),
            "state" => Ok(ObsKind::State),
            "estimate" => Ok(ObsKind::Estimate),
            "history" => {
                check_history_length(history_length)?;
                Ok(ObsKind::History { k: history_length })
            }
            _ => Err(ConfigError::new(
                "observation",
                format!("must be \"measured\", \"state\", \"history\" or \"estimate\", got {name:?}"),
            )),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            ObsKind::Measured => "measured",
            ObsKind::State => "state",
            ObsKind::History { .. } => "history",
            ObsKind::Estimate => "estimate",
        }
    }

    /// Whether the reading to feed is the true state instead of the measured one.
    pub fn reads_true_state(self) -> bool {
        self == ObsKind::State
    }
}

fn check_history_length(k: usize) -> Result<(), ConfigError> {
    if (1..=MAX_HISTORY_LENGTH).contains(&k) {
        Ok(())
    } else {
        Err(ConfigError::new("history_length", format!("must be an int in [1, {MAX_HISTORY_LENGTH}], got {k}")))
    }
}

/// How one state-like reading is laid out in a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `[x, x_dot, theta, theta_dot]`
    Raw,
    /// `[x, x_dot, cos theta, sin theta, theta_dot]`: continuous through the
    /// +-pi seam, for tasks where the pendulum goes all the way round.
    Trig,
}

impl Layout {
    pub fn parse(name: &str) -> Result<Layout, ConfigError> {
        match name {
            "raw" => Ok(Layout::Raw),
            "trig" => Ok(Layout::Trig),
            _ => Err(ConfigError::new("layout", format!("must be \"raw\" or \"trig\", got {name:?}"))),
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Layout::Raw => "raw",
            Layout::Trig => "trig",
        }
    }

    /// Entries of one reading.
    pub fn width(self) -> usize {
        match self {
            Layout::Raw => 4,
            Layout::Trig => 5,
        }
    }

    /// The default bounds of one reading's entries.
    pub fn bounds(self) -> &'static [f64] {
        match self {
            Layout::Raw => &[X_BOUND_M, X_DOT_BOUND_M_S, THETA_BOUND_RAD, THETA_DOT_BOUND_RAD_S],
            Layout::Trig => &[X_BOUND_M, X_DOT_BOUND_M_S, 1.0, 1.0, THETA_DOT_BOUND_RAD_S],
        }
    }

    /// Writes `r` in this layout, each entry clipped to its bound, into `out`
    /// (which holds at least [`Layout::width`] entries). The angle is wrapped
    /// to -pi..pi first: the true state's angle is continuous (3.22 rad is
    /// -3.06 rad, not the bound 3.14); a measured one is already wrapped.
    #[inline]
    fn write(self, r: &[f64; 4], bounds: &[f64], out: &mut [f32]) {
        let clip = |v: f64, k: usize| v.clamp(-bounds[k], bounds[k]) as f32;
        match self {
            Layout::Raw => {
                out[0] = clip(r[0], 0);
                out[1] = clip(r[1], 1);
                out[2] = clip(crate::sensors::wrap_angle(r[2]), 2);
                out[3] = clip(r[3], 3);
            }
            Layout::Trig => {
                let (s, c) = r[2].sin_cos();
                out[0] = clip(r[0], 0);
                out[1] = clip(r[1], 1);
                out[2] = clip(c, 2);
                out[3] = clip(s, 3);
                out[4] = clip(r[3], 4);
            }
        }
    }
}

/// The last `k` readings and commands, in ring buffers (newest at `head`).
#[derive(Debug, Clone)]
struct History {
    readings: Vec<[f64; 4]>,
    /// Normalized commands, clipped to [-1, 1].
    commands: Vec<f64>,
    head: usize,
}

impl History {
    fn new(k: usize) -> Self {
        History { readings: vec![[0.0; 4]; k], commands: vec![0.0; k], head: 0 }
    }

    fn fill(&mut self, reading: &[f64; 4]) {
        self.readings.fill(*reading);
        self.commands.fill(0.0);
        self.head = 0;
    }

    fn push(&mut self, reading: &[f64; 4], command_normalized: f64) {
        self.head = (self.head + 1) % self.readings.len();
        self.readings[self.head] = *reading;
        self.commands[self.head] = command_normalized.clamp(-COMMAND_BOUND, COMMAND_BOUND);
    }

    /// Index of the entry `j` periods before the newest.
    fn ago(&self, j: usize) -> usize {
        let k = self.readings.len();
        (self.head + k - j) % k
    }
}

/// Per-environment observer: fed a reading and the sent command every
/// period, writes the observation row.
#[derive(Debug, Clone)]
pub struct Observer {
    kind: ObsKind,
    layout: Layout,
    command_limit: f64,
    /// Bounds of one reading's entries in the layout.
    reading_bounds: [f64; 5],
    /// Measured / State: the last reading.
    latest: [f64; 4],
    history: Option<History>,
    estimator: Option<Box<Estimator>>,
}

impl Observer {
    /// An observer of `kind` in `layout`, for a rig described by `model`
    /// (the nominal model: the estimator's physics and noise figures).
    ///
    /// `command_limit`: the amplifier range (A or V) used to normalise
    /// commands to [-1, 1].
    pub fn new(kind: ObsKind, layout: Layout, model: &Model, command_limit: f64) -> Result<Observer, ConfigError> {
        if !(command_limit.is_finite() && command_limit > 0.0) {
            return Err(ConfigError::new("command_limit", format!("must be finite and > 0 (A or V), got {command_limit}")));
        }
        if let ObsKind::History { k } = kind {
            check_history_length(k)?;
        }
        let mut reading_bounds = [f64::INFINITY; 5];
        reading_bounds[..layout.width()].copy_from_slice(layout.bounds());
        Ok(Observer {
            kind,
            layout,
            command_limit,
            reading_bounds,
            latest: [0.0; 4],
            history: match kind {
                ObsKind::History { k } => Some(History::new(k)),
                _ => None,
            },
            estimator: (kind == ObsKind::Estimate).then(|| Box::new(Estimator::new(model))),
        })
    }

    /// Replaces the bounds of one reading's entries (one per layout entry, each > 0).
    pub fn with_reading_bounds(mut self, bounds: &[f64]) -> Result<Observer, ConfigError> {
        let w = self.layout.width();
        if bounds.len() != w {
            return Err(ConfigError::new("obs_bound", format!("expected {w} entries, got {}", bounds.len())));
        }
        for (k, b) in bounds.iter().enumerate() {
            if b.is_nan() || *b <= 0.0 {
                return Err(ConfigError::new(format!("obs_bound[{k}]"), format!("must be > 0, got {b}")));
            }
        }
        self.reading_bounds[..w].copy_from_slice(bounds);
        Ok(self)
    }

    pub fn kind(&self) -> ObsKind {
        self.kind
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    pub fn command_limit(&self) -> f64 {
        self.command_limit
    }

    /// Entries this observer writes.
    pub fn width(&self) -> usize {
        let w = self.layout.width();
        match self.kind {
            ObsKind::History { k } => k * w + k,
            _ => w,
        }
    }

    /// +- bound of each entry (the row is clipped to it).
    pub fn bounds(&self) -> Vec<f64> {
        let reading = &self.reading_bounds[..self.layout.width()];
        match self.kind {
            ObsKind::History { k } => {
                let mut b: Vec<f64> = (0..k).flat_map(|_| reading.iter().copied()).collect();
                b.extend(std::iter::repeat_n(COMMAND_BOUND, k));
                b
            }
            _ => reading.to_vec(),
        }
    }

    /// Start of an episode: the first reading `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
    pub fn reset(&mut self, reading: &[f64; 4]) {
        self.latest = *reading;
        if let Some(h) = &mut self.history {
            h.fill(reading);
        }
        if let Some(e) = &mut self.estimator {
            e.reset(reading);
        }
    }

    /// Every control period: the new reading and the command (A or V, after
    /// clipping to the amplifier range) sent in the period that just ended.
    /// A command beyond +-`command_limit` is clipped to it here too.
    pub fn update(&mut self, reading: &[f64; 4], command_sent: f64) {
        let command_sent = command_sent.clamp(-self.command_limit, self.command_limit);
        self.latest = *reading;
        if let Some(h) = &mut self.history {
            h.push(reading, command_sent / self.command_limit);
        }
        if let Some(e) = &mut self.estimator {
            e.update(reading, command_sent);
        }
    }

    /// The state-like part the row shows: the reading, or the estimate.
    pub fn current(&self) -> [f64; 4] {
        match &self.estimator {
            Some(e) => e.estimate(),
            None => self.latest,
        }
    }

    /// Writes the observation row, clipped to [`Observer::bounds`], into
    /// `out[..width]`. A shorter `out` gets nothing (the caller sizes it from
    /// [`Observer::width`]).
    pub fn write(&self, out: &mut [f32]) {
        if out.len() < self.width() {
            return;
        }
        let (w, b) = (self.layout.width(), &self.reading_bounds[..]);
        match &self.history {
            None => self.layout.write(&self.current(), b, out),
            Some(h) => {
                let k = h.readings.len();
                for j in 0..k {
                    let i = h.ago(j);
                    self.layout.write(&h.readings[i], b, &mut out[j * w..(j + 1) * w]);
                    out[k * w + j] = h.commands[i] as f32;
                }
            }
        }
    }
}
