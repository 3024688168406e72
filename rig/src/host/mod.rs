//! The host: the 200 Hz loop that runs a policy on the rig, with its
//! configuration, its safety checks and its stop report. It stands on the
//! link layer and hands its records to the log; it knows nothing of the
//! virtual rig (it cannot tell a simulated link from a real one).
//!
//! - [`config`]: the loop's options and their ranges;
//! - [`schedule`]: the clocking (anchor, phase lock, deadlines);
//! - [`sampler`]: raw frames to observations;
//! - [`safety`]: the checks that stop a run;
//! - [`round_trip`]: the command round trip, from the rig's echo;
//! - [`stop`], [`report`]: why a run ended, and what it did;
//! - [`record`]: one log record per cycle, and the log's metadata;
//! - [`control_loop`]: the cycle itself.

pub(crate) mod config;
pub(crate) mod control_loop;
pub(crate) mod record;
pub(crate) mod report;
pub(crate) mod round_trip;
pub(crate) mod safety;
pub(crate) mod sampler;
pub(crate) mod schedule;
pub(crate) mod stop;
