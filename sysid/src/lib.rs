//! # sysid: where the rig model and the measurements disagree
//!
//! The workflow of issue 6: replay a measured log through the model
//! ([`replay`]), measure the gap per channel ([`experiment`]), localize it in
//! time and by region ([`regions`]), fit each missing catalog effect
//! ([`candidates`], [`optimize`]) and name the ones that close the gap
//! significantly ([`select`]); write the summary, report and plots
//! ([`report`], [`plots`]). [`synth`] makes measured-like logs with hidden
//! effects; [`statics`] runs the report's own static tables (Table 2, Table 5)
//! through the same loop. [`sensitivity`] says which effects a log cannot
//! identify, and what experiment would; [`design`] describes and simulates
//! that experiment.

pub use error::{Error, Result};

pub mod candidates;
pub mod cli;
pub mod contest;
pub mod data;
pub mod design;
pub mod error;
pub mod experiment;
pub mod lookalike;
pub mod optimize;
pub mod plots;
pub mod refine;
pub mod regions;
pub mod report;
pub mod replay;
pub mod select;
pub mod sensitivity;
pub mod statics;
pub mod synth;
pub mod workflow;
