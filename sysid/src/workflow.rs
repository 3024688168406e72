//! The whole diagnosis of one log: gap before, identification, gap after.

use env_core::Profile;

use crate::data::Log;
use crate::experiment::{floor_gap, gap, Gap};
use crate::options::Options;
use crate::replay::{ReplayMode, TimeSeries};
use crate::select::{identify, Outcome};

/// Default shooting horizon for balancing logs: 0.2 s at 200 Hz, shorter
/// than the time the upright pendulum needs to double a state error.
pub const DEFAULT_HORIZON_SAMPLES: usize = 40;

/// The result of diagnosing a log.
pub struct Diagnosis {
    pub experiment: TimeSeries,
    pub nominal: Profile,
    pub gap_before: Gap,
    pub gap_after: Gap,
    /// What a model that predicts the log exactly would leave
    /// ([`crate::experiment::floor_gap`]).
    pub floor: Gap,
    pub outcome: Outcome,
}

/// Diagnoses a log against a nominal profile.
pub fn diagnose(log: Log, nominal: &Profile, mode: Option<ReplayMode>, opts: &Options) -> Diagnosis {
    let mode = mode.unwrap_or_else(|| ReplayMode::auto(&log, DEFAULT_HORIZON_SAMPLES));
    let max_u = log.u.iter().fold(0.0f64, |m, u| m.max(u.abs()));
    let experiment = TimeSeries::new(log, mode, nominal);
    let gap_before = gap(&experiment, nominal);
    let outcome = identify(&experiment, nominal, max_u, opts);
    let gap_after = gap(&experiment, &outcome.profile);
    let floor = floor_gap(&experiment);
    Diagnosis { experiment, nominal: nominal.clone(), gap_before, gap_after, floor, outcome }
}
