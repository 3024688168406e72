//! The loop's side of the live stream: a bounded queue it never waits on.
//!
//! The loop hands each record to the stream beside the log ([`LiveTee`]);
//! [`LiveFeed::offer`] puts it in the queue if there is room, else drops
//! and counts it, and returns at once either way: no lock held across a
//! wait, no allocation (std's bounded channel is a preallocated ring), no
//! output. A stream that falls more than [`LIVE_QUEUE`] records behind
//! (its thread starved) loses records, never the loop's deadline.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};

use crate::host::record::RecordSink;
use crate::log::file::Meta;
use crate::log::record::Record;

/// Records the queue holds: 10 s at 200 Hz.
pub const LIVE_QUEUE: usize = 2000;

/// What goes down the queue.
#[derive(Debug)]
pub enum Item {
    /// The run starts: its log header.
    Start(Box<Meta>),
    Record(Record),
    /// The run ended (`reason`), with what the feed dropped.
    End { reason: String, dropped: u64 },
}

/// The sending end of the live stream's queue.
#[derive(Debug)]
pub struct LiveFeed {
    tx: SyncSender<Item>,
    offered: u64,
    dropped: u64,
}

/// A feed whose queue holds `capacity` items, and its receiving end.
pub fn live_feed(capacity: usize) -> (LiveFeed, Receiver<Item>) {
    let (tx, rx) = sync_channel(capacity.max(1));
    (LiveFeed { tx, offered: 0, dropped: 0 }, rx)
}

impl LiveFeed {
    /// Queues `r` for the stream, or drops and counts it when the queue is
    /// full or the stream has gone; never waits. True if queued.
    pub fn offer(&mut self, r: Record) -> bool {
        self.offered += 1;
        self.try_send(Item::Record(r))
    }

    /// Queues the run's start (its log header); never waits.
    pub fn start(&mut self, meta: &Meta) -> bool {
        self.try_send(Item::Start(Box::new(meta.clone())))
    }

    fn try_send(&mut self, item: Item) -> bool {
        match self.tx.try_send(item) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped += 1;
                false
            }
        }
    }

    /// Records offered so far.
    pub fn offered(&self) -> u64 {
        self.offered
    }

    /// Items dropped so far (the queue full, or the stream gone).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Tells the stream the run ended. Waits for room: only after the
    /// loop, never in it.
    pub fn end(&self, reason: &str) {
        let _ = self.tx.send(Item::End { reason: reason.to_string(), dropped: self.dropped });
    }
}

/// The loop's record sink with a live stream beside it: every record goes
/// to the log as before, and is offered to the stream. The log alone
/// decides whether the run can go on ([`RecordSink::failure`]): a stream
/// that falls behind drops records, it never stops a run.
pub struct LiveTee<'a> {
    pub log: &'a mut dyn RecordSink,
    pub live: &'a mut LiveFeed,
}

impl RecordSink for LiveTee<'_> {
    fn append(&mut self, r: Record) {
        self.log.append(r);
        self.live.offer(r);
    }
    fn failure(&self) -> Option<String> {
        self.log.failure()
    }
}
