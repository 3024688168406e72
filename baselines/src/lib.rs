//! # baselines: the report's controllers and their design
//!
//! - [`lqr`]: discrete LQR on the zero-order-hold model (discrete Riccati on nalgebra);
//! - [`controllers`]: the report's rig controllers (LQR on measured states,
//!   force-to-current maps with and without dead-zone compensation, voltage);
//! - [`rollout`]: closed-loop runs inside the Rust batch, no Python per step.

pub mod controllers;
pub mod lqr;
pub mod metrics;
pub mod recovery;
pub mod reference;
pub mod rollout;
pub mod sweep;
