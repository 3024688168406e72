//! The start-up sequence, run before a policy gets the motor: its
//! configuration, the state machine (pure logic, one step per sensor
//! frame) and its run over a link. Beside the host loop, on the link layer.

pub(crate) mod config;
pub(crate) mod drive;
pub(crate) mod machine;
