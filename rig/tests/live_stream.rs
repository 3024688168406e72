//! `deploy --live` (issue 35, part 4): the run streamed to Foxglove over its
//! WebSocket protocol while it goes, on the MCAP export's channels, and
//! never waited on by the loop.
//!
//! - A client (tests/common/foxglove_client.rs, written from the protocol
//!   spec on `tungstenite`) connects to a deployment on `sim://` and takes
//!   every message; the channels advertised are the MCAP export's of the
//!   run's log (topic, encoding, schema name and schema, byte for byte),
//!   and every message is the export's message for the same record.
//! - A stream whose queue is full and never drained drops records: the
//!   run on the simulated clock is the same, record for record, as without
//!   a stream.
//! - A bad `--live`, or one whose port is taken, is refused by name before
//!   the rig is connected.
//!
//! No wall clock: the server closes when the client has taken the end
//! (the linger is only an upper bound), and the loops run in virtual time.

mod common;
#[path = "common/foxglove_client.rs"]
mod foxglove_client;

use std::collections::BTreeMap;
use std::io::Cursor;
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use rig::{DeployOptions, HostConfig, LiveTee, Record, SimSpec, StopReason};
use serde_json::Value;

use foxglove_client::{Client, Received};

const BIN: &str = env!("CARGO_BIN_EXE_cartpend-rig");

/// The run's MCAP export: topic -> (schema name, schema), topic -> [(log time, body)].
type Export = (BTreeMap<String, (String, String)>, BTreeMap<String, Vec<(u64, Value)>>);

fn export_of(log: &rig::LogContents) -> Export {
    let mut c = Cursor::new(Vec::new());
    rig::write_mcap(&mut c, log, None).unwrap();
    let bytes = c.into_inner();
    let (mut schemas, mut msgs): Export = Default::default();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let s = m.channel.schema.as_ref().unwrap();
        assert_eq!((m.channel.message_encoding.as_str(), s.encoding.as_str()), ("json", "jsonschema"));
        schemas.insert(m.channel.topic.clone(), (s.name.clone(), String::from_utf8(s.data.to_vec()).unwrap()));
        msgs.entry(m.channel.topic.clone()).or_default().push((m.log_time, serde_json::from_slice(&m.data).unwrap()));
    }
    (schemas, msgs)
}

/// Deploys lqr on `sim://` for `seconds` with `--live` on a free port; a
/// client connects when the server says where it is (before the rig is
/// connected), subscribes to everything, and reads until the stream's end.
fn deploy_watched(seconds: f64, log: &std::path::Path) -> (rig::Deployment, Watched) {
    let mut opts = DeployOptions::new("sim://", seconds, log.to_path_buf());
    opts.status_every_s = 0.0;
    opts.live = Some("127.0.0.1:0".into());
    // Room for the whole run in both queues. The server closes when the
    // client has left; the linger only ends a test that went wrong (the
    // client then sees the close, and the checks fail rather than hang).
    opts.live_options.queue = 1 << 16;
    opts.live_options.backlog = 1 << 16;
    opts.live_options.linger = Duration::from_secs(120);
    let reader: Mutex<Option<std::thread::JoinHandle<Watched>>> = Mutex::new(None);
    let say = |line: &str| {
        let Some(url) = line.strip_prefix("live: Foxglove WebSocket server on ").and_then(|r| r.split_whitespace().next()) else { return };
        let mut client = Client::connect(url);
        client.subscribe_all();
        *reader.lock().unwrap() = Some(std::thread::spawn(move || read_to_the_end(client)));
    };
    let d = rig::deploy(&opts, rig::policy_by_name("lqr").unwrap(), Arc::new(AtomicBool::new(false)), &say).unwrap();
    let watched = reader.lock().unwrap().take().expect("deploy said where the stream is").join().unwrap();
    (d, watched)
}

/// What the client saw: the server's name, its channels, every message.
struct Watched {
    server_name: String,
    channels: Vec<foxglove_client::Advertised>,
    got: Vec<Received>,
}

/// Every message until the stream's last event; then the client leaves
/// (which lets the server close at once).
fn read_to_the_end(mut client: Client) -> Watched {
    let mut got = Vec::new();
    while let Some(m) = client.next() {
        let end = m.topic == rig::TOPIC_EVENTS && m.body["message"].as_str().unwrap().starts_with(rig::LIVE_END);
        got.push(m);
        if end {
            break;
        }
    }
    let (server_name, channels) = (client.server_name.clone(), client.channels.clone());
    client.close();
    Watched { server_name, channels, got }
}

#[test]
fn a_live_deploy_streams_the_mcap_exports_channels_and_every_record() {
    let log = common::temp_path("live.log");
    let _ = std::fs::remove_file(&log);
    let (d, Watched { server_name, channels, got }) = deploy_watched(3.0, &log);
    assert_eq!(d.report.reason(), &StopReason::Completed);
    assert_eq!(d.live, Some(rig::LiveStats { records_sent: d.log_records, records_dropped: 0 }));
    assert_eq!(server_name, "cartpend-rig");
    let contents = rig::read_log(&log).unwrap();
    let (schemas, exported) = export_of(&contents);

    // The channels: the export's, but the virtual rig's true state (the
    // host does not know it during a run; the export has it with --truth).
    let advertised: BTreeMap<String, (String, String)> = channels.iter().map(|c| (c.topic.clone(), (c.schema_name.clone(), c.schema.clone()))).collect();
    assert_eq!(advertised, schemas);
    assert!(!advertised.contains_key(rig::TOPIC_TRUTH));
    for c in &channels {
        assert_eq!((c.encoding.as_str(), c.schema_encoding.as_str()), ("json", "jsonschema"), "{}", c.topic);
    }

    let mut live: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    for m in got {
        live.entry(m.topic).or_default().push((m.log_time, m.body));
    }
    // Every reading, latched command and command sent: the export's, in order.
    for topic in [rig::TOPIC_READING, rig::TOPIC_LATCHED, rig::TOPIC_COMMAND] {
        assert!(exported[topic].len() >= 590, "{topic}: {} messages in the export", exported[topic].len());
        assert_eq!(live[topic].len(), exported[topic].len(), "{topic}");
        for (i, (l, e)) in live[topic].iter().zip(&exported[topic]).enumerate() {
            assert_eq!(l, e, "{topic} message {i}");
        }
    }
    // The run's header (the export adds what it read of the file).
    let meta = &live[rig::TOPIC_META];
    assert_eq!(meta.len(), 1);
    let header: BTreeMap<String, String> = serde_json::from_value(meta[0].1["meta"].clone()).unwrap();
    assert_eq!(header, contents.meta);
    // The events: the export's, then the stream's end with the run's.
    let mut events = live[rig::TOPIC_EVENTS].clone();
    let end = events.pop().unwrap();
    assert_eq!(end.1["message"].as_str().unwrap(), format!("{} run completed; {}", rig::LIVE_END, d.live.unwrap()));
    assert_eq!(end.0, exported[rig::TOPIC_COMMAND].last().unwrap().0, "at the last cycle");
    let key = |v: &Vec<(u64, Value)>| {
        let mut k: Vec<String> = v.iter().map(|(t, b)| format!("{t} {b}")).collect();
        k.sort();
        k
    };
    assert_eq!(key(&events), key(&exported[rig::TOPIC_EVENTS]));
    assert!(events.iter().any(|e| e.1["message"].as_str().unwrap().starts_with("stop at cycle")));
}

/// lqr for `seconds` on `sim://` in virtual time, its records into `sink`.
fn sim_run(seconds: f64, sink: &mut dyn rig::RecordSink) -> rig::RunReport {
    let mut sim = rig::Sim::start(&SimSpec::new()).unwrap();
    let mut policy = rig::policy_by_name("lqr").unwrap();
    let model = common::model();
    rig::run_loop(&mut sim.host_link, &model, policy.as_mut(), &HostConfig::new(seconds), Some(sink), &AtomicBool::new(false), &mut |_| {}).unwrap()
}

#[test]
fn a_full_live_queue_drops_and_counts_and_the_run_is_the_same_record_for_record() {
    let mut alone: Vec<Record> = Vec::new();
    let rep_alone = sim_run(2.0, &mut alone);
    // A queue of 16 that nobody drains: full from the 17th record on.
    let (mut feed, rx) = rig::live_feed(16);
    let mut teed: Vec<Record> = Vec::new();
    let rep_teed = sim_run(2.0, &mut LiveTee { log: &mut teed, live: &mut feed });
    assert_eq!(rep_teed.reason(), &StopReason::Completed);
    assert_eq!((rep_teed.cycles, rep_teed.deadline_misses, rep_teed.frames_received), (rep_alone.cycles, rep_alone.deadline_misses, rep_alone.frames_received));
    assert_eq!(rep_teed.deadline_misses, 0);
    assert!(teed == alone, "the log is the same with a full stream beside it");
    assert!(teed.len() >= 400);
    assert_eq!(feed.offered(), teed.len() as u64);
    assert_eq!(feed.dropped(), teed.len() as u64 - 16);
    // The queue holds the first 16, as they were.
    let queued: Vec<Record> = rx.try_iter().map(|i| match i {
        rig::LiveItem::Record(r) => r,
        other => panic!("{other:?}"),
    }).collect();
    assert_eq!(queued, teed[..16].to_vec());
    // A stream that has gone (its thread ended) is a drop too, never an error.
    drop(rx);
    assert!(!feed.offer(teed[0]));
    assert_eq!(feed.dropped(), teed.len() as u64 - 15);
}

fn deploy_err(live: &str, log: &std::path::Path) -> String {
    let out = Command::new(BIN)
        .args(["deploy", "--rig", "sim://", "--seconds", "1", "--status-every", "0", "--log"])
        .arg(log)
        .args(["--live", live])
        .output()
        .unwrap();
    assert!(!out.status.success(), "--live {live} was accepted");
    let text = String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(!text.contains("link:") && !text.contains("deploying"), "the rig was connected first: {text}");
    assert!(!log.exists(), "a log was made: {text}");
    text
}

#[test]
fn a_bad_live_address_or_a_port_in_use_is_refused_by_name_before_the_rig_is_connected() {
    let log = common::temp_path("live-bad.log");
    let _ = std::fs::remove_file(&log);
    for bad in ["nonsense", "8765", "127.0.0.1", "127.0.0.1:99999", "example.org:8765", "localhost:-3"] {
        let e = deploy_err(bad, &log);
        assert!(e.contains("--live") && e.contains("ADDR:PORT"), "--live {bad}: {e}");
    }
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let e = deploy_err(&format!("127.0.0.1:{port}"), &log);
    assert!(e.contains(&format!("--live: cannot listen on 127.0.0.1:{port}")) && e.contains("in use"), "{e}");
}
