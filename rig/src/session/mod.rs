//! The loop driven one step at a time from outside (`cartpend.RigEnv`):
//! the session's options, the channel between the loop and its caller,
//! and the session that runs episode after episode.

pub(crate) mod channel;
pub(crate) mod driver;
pub(crate) mod options;
