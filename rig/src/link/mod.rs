//! The link layer: everything between the host's loops and the rig that
//! is about bytes and time, and nothing about the cart. Lowest of the
//! crate's layers but the checks and the error type; the host, the
//! start-up and the virtual rig all stand on it.
//!
//! - [`frames`]: the frame layout, encoding and the streaming decoder;
//! - [`protocol`]: what the frames mean to each side (freshness, the newest
//!   command, the safe stop);
//! - [`transport`]: UDP and serial behind one trait;
//! - [`framed`]: a transport, a decoder and a clock as one [`framed::Link`];
//! - [`key`], [`guard`]: the session key, and who a side listens to (the
//!   authenticated session: signatures, replays, the rig's one host);
//! - [`clock`]: the time the loops run on, real or simulated.

pub(crate) mod clock;
pub(crate) mod framed;
pub(crate) mod frames;
pub(crate) mod guard;
pub(crate) mod key;
pub(crate) mod protocol;
pub(crate) mod transport;
