//! The live stream of a deployment (`cartpend-rig deploy --live
//! ADDR:PORT`): a Foxglove WebSocket server (the `foxglove` crate) that
//! shows the run as it goes, on the channels and schemas of the MCAP export
//! ([`crate::log::channels`]), so a Foxglove layout works on both: the
//! scope a rig operator keeps open.
//!
//! The 200 Hz loop never waits on it: it hands each record to the stream
//! as it hands it to the log ([`feed::LiveTee`]), through a bounded queue
//! that drops (and counts) a record when full rather than block
//! ([`feed::LiveFeed`]). A thread of the stream's own turns records into
//! messages and logs them to the server, whose runtime has one worker
//! thread; each client has its own backlog, whose oldest messages go when
//! it falls behind. The server is read-only: it offers no publishing,
//! services or parameters, so a client sees the run and cannot touch it.
//!
//! Above the log (its channels) and the host loop's record sink, below the
//! episode and the deployment that start it.

pub(crate) mod address;
pub(crate) mod feed;
pub(crate) mod server;
