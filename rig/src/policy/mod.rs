//! Policies: the trait the loop calls ([`interface::Policy`]), the designed
//! controllers, the wrappers that change a policy's range or task, and an
//! exported stable-baselines3 MLP evaluated in Rust.

pub(crate) mod controllers;
pub(crate) mod interface;
pub(crate) mod mlp;
pub(crate) mod wrappers;
