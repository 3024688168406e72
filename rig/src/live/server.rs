//! The live stream's server: a Foxglove WebSocket server (the `foxglove`
//! crate) on a runtime of its own with one worker thread, and the thread
//! that turns the loop's records into its messages ([`forward`]).
//!
//! It binds when the deployment starts, before the rig is connected, so a
//! port in use is refused before anything moves. At the end of the run it
//! tells the clients so (an `/events` message), then stays up until they
//! have left or [`LiveOptions::linger`] has passed, so that a scope gets
//! the end of the run before the server closes.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::mpsc::Receiver;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle};
use serde_json::Value;

use crate::error::{Error, Result};
use crate::live::address::parse_live_address;
use crate::live::feed::{live_feed, Item, LiveFeed, LIVE_QUEUE};
use crate::log::channels::{channels, host_ns, meta_message, record_messages, Units, MESSAGE_ENCODING, SCHEMA_ENCODING, TOPIC_EVENTS, TOPIC_META};
use crate::log::events::{level, start_event, Event, EventTracker};
use crate::log::file::Meta;
use crate::log::record::flags;

/// How the live stream queues and ends.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Records the loop's queue holds ([`LIVE_QUEUE`]).
    pub queue: usize,
    /// Messages each client's backlog holds before its oldest go
    /// (4096: about 7 s of a run's 600 messages a second).
    pub backlog: usize,
    /// How long the server stays up after the run for its clients to
    /// take the end (it closes as soon as they have all left).
    pub linger: Duration,
}

impl Default for LiveOptions {
    fn default() -> Self {
        LiveOptions { queue: LIVE_QUEUE, backlog: 4096, linger: Duration::from_secs(1) }
    }
}

/// What the stream did: records it sent, and those the loop's queue dropped.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LiveStats {
    pub records_sent: u64,
    pub records_dropped: u64,
}

impl std::fmt::Display for LiveStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "live stream: {} records sent, {} dropped (the stream fell behind)", self.records_sent, self.records_dropped)
    }
}

/// A running live stream: its server, and the feed the loop writes to.
pub struct LiveServer {
    addr: SocketAddr,
    feed: Option<LiveFeed>,
    forwarder: Option<JoinHandle<LiveStats>>,
    /// Dropped last: the server's tasks run on it.
    runtime: Option<tokio::runtime::Runtime>,
}

impl LiveServer {
    /// Starts the stream at `addr` (`--live ADDR:PORT`, named `field` in
    /// its errors) for a run whose log header is `meta` (its drive names
    /// the command fields).
    pub fn start(field: &str, addr: &str, meta: &Meta, opts: &LiveOptions) -> Result<LiveServer> {
        let want = parse_live_address(field, addr)?;
        let units = Units::of(meta)?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name("rig-live-ws")
            .enable_all()
            .build()
            .map_err(|e| Error::System(format!("{field}: cannot start the server's runtime: {e}")))?;
        let ctx = Context::new();
        let topics = advertise(&ctx, &units).map_err(|e| Error::System(format!("{field}: {e}")))?;
        let host = match want {
            SocketAddr::V4(a) => a.ip().to_string(),
            SocketAddr::V6(a) => format!("[{}]", a.ip()),
        };
        let server = WebSocketServer::new().name("cartpend-rig").context(&ctx).bind(host, want.port()).message_backlog_size(opts.backlog);
        let handle = runtime.block_on(server.start()).map_err(|e| Error::config(field, format!("cannot listen on {want}: {e}")))?;
        let addr = SocketAddr::new(want.ip(), handle.port());
        let (feed, rx) = live_feed(opts.queue);
        let linger = opts.linger;
        let forwarder = std::thread::Builder::new()
            .name("rig-live-feed".into())
            .spawn(move || forward(rx, Stream { topics, units, handle, _ctx: ctx }, linger))
            .map_err(|e| Error::System(format!("{field}: {e}")))?;
        Ok(LiveServer { addr, feed: Some(feed), forwarder: Some(forwarder), runtime: Some(runtime) })
    }

    /// Where it listens (the port chosen, for port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL a Foxglove client opens.
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// The feed the loop writes to.
    pub fn feed(&mut self) -> &mut LiveFeed {
        self.feed.as_mut().expect("the feed lives until finish")
    }

    /// Ends the stream after the run (`reason`: how it ended): the clients
    /// get the rest and the end, then the server closes.
    pub fn finish(mut self, reason: &str) -> LiveStats {
        if let Some(feed) = self.feed.take() {
            feed.end(reason);
        }
        self.join()
    }

    fn join(&mut self) -> LiveStats {
        self.feed = None;
        let stats = self.forwarder.take().and_then(|t| t.join().ok()).unwrap_or_default();
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
        stats
    }
}

impl Drop for LiveServer {
    /// A deployment that failed before its run: the server closes.
    fn drop(&mut self) {
        self.join();
    }
}

/// The server and its channels, owned by the forwarding thread.
struct Stream {
    topics: BTreeMap<&'static str, Arc<RawChannel>>,
    units: Units,
    handle: WebSocketServerHandle,
    _ctx: Arc<Context>,
}

impl Stream {
    fn send(&self, topic: &'static str, t_ns: u64, body: &Value) {
        if let Some(c) = self.topics.get(topic) {
            c.log_with_meta(body.to_string().as_bytes(), PartialMetadata { log_time: Some(t_ns) });
        }
    }

    fn events(&self, ev: &mut Vec<Event>) {
        for e in ev.drain(..) {
            self.send(TOPIC_EVENTS, e.t_ns, &e.to_json());
        }
    }
}

/// The channels of the MCAP export, advertised on `ctx` (no true state:
/// the host does not know it during a run).
fn advertise(ctx: &Arc<Context>, units: &Units) -> std::result::Result<BTreeMap<&'static str, Arc<RawChannel>>, foxglove::FoxgloveError> {
    let mut out = BTreeMap::new();
    for c in channels(units, false) {
        let schema = Schema::new(c.schema_name, SCHEMA_ENCODING, c.schema.to_string().into_bytes());
        let ch = ChannelBuilder::new(c.topic).context(ctx).message_encoding(MESSAGE_ENCODING).schema(schema).build_raw()?;
        out.insert(c.topic, ch);
    }
    Ok(out)
}

/// The forwarding thread: each item of the queue to its messages, the
/// events as they happen; at the end, the end event, the linger, the close.
fn forward(rx: Receiver<Item>, stream: Stream, linger: Duration) -> LiveStats {
    let mut stats = LiveStats::default();
    let mut tracker = EventTracker::default();
    let mut ev = Vec::new();
    let mut t0_us = None;
    let mut last_ns = 0;
    let mut ended = false;
    while let Ok(item) = rx.recv() {
        match item {
            Item::Start(meta) => {
                stream.send(TOPIC_META, 0, &meta_message(&meta, 0, 0, 0));
                ev.push(start_event(&meta));
            }
            Item::Record(r) => {
                if r.has(flags::FRESH) && t0_us.is_none() {
                    t0_us = Some(r.rig_time_us);
                }
                for m in record_messages(&r, &stream.units, t0_us.unwrap_or(0)) {
                    stream.send(m.topic, m.t_ns, &m.body);
                }
                tracker.on_record(&r, &mut ev);
                stats.records_sent += 1;
                last_ns = host_ns(r.t_s);
            }
            Item::End { reason, dropped } => {
                stats.records_dropped = dropped;
                tracker.finish(&mut ev);
                let lvl = if dropped > 0 { level::WARNING } else { level::INFO };
                ev.push(Event { t_ns: last_ns, level: lvl, message: format!("{LIVE_END} {reason}; {stats}") });
                ended = true;
            }
        }
        stream.events(&mut ev);
        if ended {
            break;
        }
    }
    if ended {
        let until = Instant::now() + linger;
        while stream.handle.client_count() > 0 && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
    stream.handle.stop().wait_blocking();
    stats
}

/// How the stream's last `/events` message begins.
pub const LIVE_END: &str = "live stream ends: the run ended:";
