//! What the caller sets for an identification: the naming threshold, how
//! many effects, which rig constants are refitted with them, progress.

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
