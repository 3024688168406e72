//! # sysid: where the rig model and the measurements disagree
//!
//! The workflow of issue 6: replay a measured log through the model, measure
//! the gap per channel, localize it in time and by region, fit each missing
//! catalog effect and name the ones that close the gap significantly; write
//! the summary, report and plots. [`synthesize`] makes measured-like logs
//! with hidden effects; [`BlockedCart`] and [`SteadySpeed`] run the report's
//! own static tables (Table 2, Table 5) through the same loop. What a log
//! cannot identify is said with the experiment that would, and [`design`]
//! describes that experiment as a feedforward run, which [`settle`] checks
//! on the model's rigs before it is written.
//!
//! The modules are private and layered, each importing only those below it
//! (`tests/test_layers.py` at the repository root checks that no two import each other):
//!
//! | layer | modules |
//! |---|---|
//! | the command line | `cli` (`cartpend-sysid`; the Python wheel runs it too) |
//! | the whole diagnosis and its outputs | `design_check` (a designed run simulated and diagnosed) over `workflow`, `report`, `plots`, `design` |
//! | the loop | `select` (rounds until nothing is named) over `round` (one round) over `contest` (contenders), `lookalike` (look-alike pairs), `sensitivity` (what the log cannot show) |
//! | one candidate | `fit` (its value, held-out cost, gain), `candidates` (what is fitted, over what range), `optimize` (grids, Brent, Nelder-Mead) |
//! | the experiments | `replay` (a log replayed: free run or multiple shooting) over `refine` (a segment's start fitted) over `segment` (a segment run); `statics` (the report's tables); `regions` |
//! | data | `plausible` (the data against the profile), `data` (the CSV), `schedule` (designed runs' commands) over `synth` (measured-like logs), `experiment` (the trait, scores and gaps), `options`, `error` |

mod candidates;
pub mod cli;
mod contest;
mod data;
mod design;
mod design_check;
mod error;
mod experiment;
mod fit;
mod lookalike;
mod optimize;
mod options;
mod plausible;
mod plots;
mod refine;
mod regions;
mod replay;
mod report;
mod round;
mod segment;
mod select;
mod resolution;
mod schedule;
mod seen;
mod sensitivity;
mod statics;
mod synth;
mod workflow;

pub use candidates::{bound_of, candidate, main_key, refit_candidate, with_effect, Candidate, BOUND_COST, REFITTABLE};
pub use contest::CONTENDER_SHARE;
pub use data::{check_rate_matches, read_csv, read_csv_from, read_csv_from_limited, read_csv_limited, write_csv, DataError, Log, Repair, MAX_ABS_THETA_RAD, MAX_FILLED_PERIODS, MAX_LINE_BYTES, MAX_ROWS, MAX_THETA_NOISE_RAD, MIN_ROWS};
pub use design::{design, DesignStep, Plan, FREE_SWING_FROM_HANGING_RAD};
pub use design_check::{member_value, settle, Checked, Envelope, MemberCheck, ENVELOPE_SHARE, REFIT_FACTOR, STOP_SHARE};
pub use schedule::{amplifier_limit, breakaway_command, schedule, silence, smallest_pulse, Gentleness, AMPLIFIER_SHARE, BREAKAWAY_MARGIN, GENTLENESS, PULSE_LEVELS};
pub use error::{Error, Result};
pub use experiment::{floor_gap, gap, noise_sigma, rms, score, ChannelGap, Experiment, Fold, Gap, Score};
pub use fit::{bic_delta, rms_gain, CandidateResult, POLISH_GAIN_FRACTION, SCREEN_GAIN_FRACTION};
pub use lookalike::{are_look_alikes, Ambiguity, GAIN_SHARE, LOOK_ALIKES, SAME_FIT_RATIO, SEPARATES_RATIO};
pub use plausible::{check as check_plausible, response_correlation, Plausibility, COMMAND_LIMIT_FACTOR, RAIL_ROOM_M, WRONG_SIGN_CORRELATION};
pub use optimize::{minimize_1d, minimize_joint, Depth, Minimum, Range1, Scale, GRID_POINTS};
pub use options::{Calibration, Options};
pub use refine::{refine_group, refine_segment, Anchor, RefinedSegment, SegmentJob, ANCHOR_STANDARD_ERRORS};
pub use regions::{localize, region_masks, window_masks, RegionRow};
pub use replay::{fit_start, refine_start, rest_starts, ReplayMode, Segments, TimeSeries, FREE_SEGMENT_S, HOLDOUT_WINDOW_S, START_FIT_SAMPLES};
pub use report::{rule_text, write_static, write_time_series, Skipped, Summary, EXCESS_NOISE, WINDOW_S};
pub use round::RoundRecord;
pub use segment::{estimate_state, local_fit, local_start, predict_segment, replay_model, segments4, segments_in_lanes, MeasuredStart, Prediction, REST_HALF_WIDTH, STATE_FIT_HALF_WIDTH};
pub use select::{identify, NamedEffect, Outcome};
pub use resolution::{below_resolution, parabola, BelowResolution};
pub use seen::{seen_not_named, SeenNotNamed, SEEN_SHARE};
pub use sensitivity::{identifying_experiment, unidentifiable, Unidentifiable, SHOWS_FROM_STEP};
pub use statics::{BlockedCart, SteadySpeed, TABLE2_CURRENT_A_FORCE_N, TABLE5_VOLTAGE_V_SPEED_M_S, TABLE9_BEARING_DAMPING};
pub use synth::{centering_gain_per_m, default_amplitude, excitation, synthesize, synthesize_feedforward, truth_profile, Excitation, Hidden, SynthSpec};
pub use workflow::{diagnose, Diagnosis, DEFAULT_HORIZON_SAMPLES};
