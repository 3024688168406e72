//! # rig: the real-rig adapter
//!
//! Runs a policy trained in simulation on the cart-pendulum rig, at 200 Hz,
//! safely, with a complete log. The modules follow the signal path:
//!
//! - [`protocol`]: the framed binary wire protocol (docs/rig-protocol.md);
//! - [`transport`]: UDP and serial behind one trait, and a framed [`transport::Link`];
//! - [`convert`]: raw counts and codes to observations, exactly as env-core's sensor model;
//! - [`policy`]: the [`policy::Policy`] trait the loop calls;
//! - [`mlp_policy`]: an exported stable-baselines3 MLP evaluated in Rust (`cartpend export`);
//! - [`host`]: the fixed-rate loop with its safety stops;
//! - [`deploy`]: one deployment (connect, start-up, loop thread, log), shared by the CLI and Python;
//! - [`session`]: the loop driven step by step from outside (`cartpend.RigEnv`);
//! - [`startup`]: the start-up state machine (sensor checks, centring, re-zeroing);
//! - [`log`]: the append-only crash-safe log and its CSV export;
//! - [`virtual_rig`]: the simulator behind the protocol, with fault injection;
//! - [`timing`]: precise waits and percentile summaries;
//! - [`error`]: the crate's one error type, [`Error`], and its [`Result`].

pub mod check;
pub mod clock;
pub mod convert;
pub mod deploy;
pub mod error;
pub mod host;
pub mod log;
pub mod mlp_policy;
pub mod policy;
pub mod protocol;
pub mod session;
pub mod sim;
pub mod startup;
pub mod timing;
pub mod transport;
pub mod virtual_rig;

pub use error::{Error, Result};
