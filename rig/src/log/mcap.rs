//! A run log as an MCAP file (`cartpend-rig log export LOG --mcap OUT`), the
//! robotics log format Foxglove opens: every record of the log becomes a
//! JSON message on its channel, each channel with a JSON schema so that
//! Foxglove's Plot panel offers its numeric fields and the Raw Message panel
//! names them; the events are `foxglove.Log` messages for its Log panel.
//!
//! Channels (log time = the host cycle's scheduled time since the run
//! started, which is what orders a run; the rig's own clock is a field):
//!
//! | topic | one message per | schema |
//! |---|---|---|
//! | `/rig/reading` | sensor frame received | `cartpend.Reading` |
//! | `/rig/latched_command` | sensor frame received: the command the rig latched | `cartpend.LatchedCommand` |
//! | `/host/command` | host cycle: the command sent | `cartpend.Command` |
//! | `/sim/true_state` | virtual rig tick the log's readings came from (with `--truth`) | `cartpend.TrueState` |
//! | `/events` | stop, status change, fault, lost frames, missed deadlines, end of log | `foxglove.Log` |
//! | `/run/meta` | once, at 0 | `cartpend.RunMeta` |
//!
//! The run metadata is also the file's `cartpend.run` metadata record.
//! Commands are in the drive's units: fields end in `_a` (current drive) or `_v`.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

use serde_json::{json, Map, Value};

use crate::log::output::write_new_file;
use crate::log::truth::TruthRow;
use crate::error::{Error, Result};
use crate::link::frames::{status, FaultCode};
use crate::log::file::LogContents;
use crate::log::record::{flags, Record};
use crate::log::samples::seq_steps;

/// Topics, in the order of the table above.
pub const TOPIC_READING: &str = "/rig/reading";
pub const TOPIC_LATCHED: &str = "/rig/latched_command";
pub const TOPIC_COMMAND: &str = "/host/command";
pub const TOPIC_TRUTH: &str = "/sim/true_state";
pub const TOPIC_EVENTS: &str = "/events";
pub const TOPIC_META: &str = "/run/meta";
/// Name of the file's metadata record.
pub const METADATA_NAME: &str = "cartpend.run";

/// What an export wrote: messages per topic.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct McapSummary {
    pub messages: BTreeMap<&'static str, u64>,
}

impl McapSummary {
    pub fn total(&self) -> u64 {
        self.messages.values().sum()
    }
}

/// Writes `log` (read from `log_path`; with the virtual rig's true states
/// `truth` from `truth_path`) to `out` as MCAP, atomically (see
/// [`write_new_file`]).
pub fn export_mcap(log: &LogContents, log_path: &Path, truth: Option<(&[TruthRow], &Path)>, out: &Path) -> Result<McapSummary> {
    let mut inputs = vec![log_path];
    if let Some((_, p)) = truth {
        inputs.push(p);
    }
    let mut summary = McapSummary::default();
    write_new_file("--mcap", out, &inputs, |w| {
        summary = write_mcap(w, log, truth.map(|t| t.0))?;
        Ok(())
    })?;
    Ok(summary)
}

/// Writes the MCAP file to `w` (any seekable writer: a file, or memory in tests).
pub fn write_mcap<W: Write + Seek>(w: W, log: &LogContents, truth: Option<&[TruthRow]>) -> Result<McapSummary> {
    let units = Units::of(log)?;
    let opts = ::mcap::WriteOptions::new().compression(Some(::mcap::Compression::Zstd)).profile("").library(format!("cartpend-rig {}", env!("CARGO_PKG_VERSION")));
    let mut out = Out { w: opts.create(w).map_err(mcap_error)?, channels: BTreeMap::new(), summary: McapSummary::default() };
    out.channel(TOPIC_META, "cartpend.RunMeta", meta_schema())?;
    out.channel(TOPIC_READING, "cartpend.Reading", reading_schema())?;
    out.channel(TOPIC_LATCHED, "cartpend.LatchedCommand", latched_schema(&units))?;
    out.channel(TOPIC_COMMAND, "cartpend.Command", command_schema(&units))?;
    if truth.is_some() {
        out.channel(TOPIC_TRUTH, "cartpend.TrueState", truth_schema(&units))?;
    }
    out.channel(TOPIC_EVENTS, "foxglove.Log", log_schema())?;
    let meta: BTreeMap<String, String> = run_metadata(log);
    out.w.write_metadata(&::mcap::records::Metadata { name: METADATA_NAME.into(), metadata: meta.clone() }).map_err(mcap_error)?;
    out.message(TOPIC_META, 0, 0, &json!({ "meta": meta, "records": log.records.len(), "corrupt_records": log.corrupt, "torn_bytes": log.torn_bytes }))?;
    write_records(&mut out, log, &units, truth)?;
    for e in events(log) {
        out.message(TOPIC_EVENTS, e.t_ns, 0, &e.to_json())?;
    }
    out.w.finish().map_err(mcap_error)?;
    Ok(out.summary)
}

/// The records' messages, in log order: each sensor frame's reading, the
/// command the rig latched and its true state; each cycle's command.
fn write_records<W: Write + Seek>(out: &mut Out<W>, log: &LogContents, units: &Units, truth: Option<&[TruthRow]>) -> Result<()> {
    let t0_us = log.records.iter().find(|r| r.has(flags::FRESH)).map_or(0, |r| r.rig_time_us);
    let by_seq: BTreeMap<u32, &TruthRow> = truth.unwrap_or(&[]).iter().map(|t| (t.sensor_seq(), t)).collect();
    for r in &log.records {
        let t_ns = host_ns(r.t_s);
        if r.has(flags::FRESH) {
            let seq = r.sensor_seq;
            out.message(TOPIC_READING, t_ns, seq, &reading(r, t0_us))?;
            out.message(TOPIC_LATCHED, t_ns, seq, &latched(r, units, t0_us))?;
            if let Some(t) = by_seq.get(&seq) {
                out.message(TOPIC_TRUTH, t_ns, seq, &true_state(t, units))?;
            }
        }
        if r.has(flags::CYCLE) {
            out.message(TOPIC_COMMAND, t_ns, r.cycle as u32, &command(r, units))?;
        }
    }
    Ok(())
}

/// The log's metadata, and what the export found in the file.
fn run_metadata(log: &LogContents) -> BTreeMap<String, String> {
    let mut m: BTreeMap<String, String> = log.meta.clone().into_iter().collect();
    m.insert("log.records".into(), log.records.len().to_string());
    m.insert("log.corrupt_records".into(), log.corrupt.to_string());
    m.insert("log.torn_bytes".into(), log.torn_bytes.to_string());
    m
}

/// Host seconds to MCAP nanoseconds (a negative or NaN time is 0).
fn host_ns(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * 1e9).round() as u64
    } else {
        0
    }
}

fn mcap_error(e: ::mcap::McapError) -> Error {
    Error::Log(format!("MCAP: {e}"))
}

/// The command units of the log's drive: the code scale and the field suffix.
struct Units {
    per_code: f64,
    /// `a` (current drive, A) or `v` (voltage drive, V).
    suffix: &'static str,
}

impl Units {
    fn of(log: &LogContents) -> Result<Units> {
        let per_code = log.meta_f64("amp_units_per_code")?;
        let suffix = match log.meta.get("actuation").map(String::as_str) {
            Some("current") => "a",
            Some("voltage") => "v",
            other => return Err(Error::Log(format!("log metadata `actuation` is {other:?}, expected current or voltage"))),
        };
        Ok(Units { per_code, suffix })
    }

    /// `name_a` or `name_v`.
    fn field(&self, name: &str) -> String {
        format!("{name}_{}", self.suffix)
    }

    fn unit(&self) -> &'static str {
        if self.suffix == "a" {
            "A"
        } else {
            "V"
        }
    }
}

/// An MCAP writer and the ids of its channels.
struct Out<W: Write + Seek> {
    w: ::mcap::Writer<W>,
    channels: BTreeMap<&'static str, u16>,
    summary: McapSummary,
}

impl<W: Write + Seek> Out<W> {
    fn channel(&mut self, topic: &'static str, schema_name: &str, schema: Value) -> Result<()> {
        let sid = self.w.add_schema(schema_name, "jsonschema", schema.to_string().as_bytes()).map_err(mcap_error)?;
        let cid = self.w.add_channel(sid, topic, "json", &BTreeMap::new()).map_err(mcap_error)?;
        self.channels.insert(topic, cid);
        self.summary.messages.insert(topic, 0);
        Ok(())
    }

    fn message(&mut self, topic: &'static str, t_ns: u64, sequence: u32, v: &Value) -> Result<()> {
        let channel_id = self.channels[topic];
        let header = ::mcap::records::MessageHeader { channel_id, sequence, log_time: t_ns, publish_time: t_ns };
        self.w.write_to_known_channel(&header, v.to_string().as_bytes()).map_err(mcap_error)?;
        *self.summary.messages.get_mut(topic).expect("channel added") += 1;
        Ok(())
    }
}

/// A JSON schema of an object whose `fields` are all required: `(name, type, description)`.
fn object_schema(title: &str, fields: &[(String, &str, String)]) -> Value {
    let mut props = Map::new();
    for (name, ty, doc) in fields {
        // serde_json writes a non-finite number as null.
        let ty = if *ty == "number" { json!(["number", "null"]) } else { json!(ty) };
        props.insert(name.clone(), json!({ "type": ty, "description": doc }));
    }
    let required: Vec<&String> = fields.iter().map(|f| &f.0).collect();
    json!({ "$schema": "http://json-schema.org/draft-07/schema#", "title": title, "type": "object", "properties": props, "required": required })
}

fn f(name: &str, ty: &'static str, doc: &str) -> (String, &'static str, String) {
    (name.to_string(), ty, doc.to_string())
}

fn meta_schema() -> Value {
    let mut s = object_schema(
        "cartpend.RunMeta",
        &[
            f("meta", "object", "the log header's key = value pairs (policy, rig, profile, scales, period)"),
            f("records", "integer", "records read from the log"),
            f("corrupt_records", "integer", "records whose CRC failed (skipped)"),
            f("torn_bytes", "integer", "bytes of a torn last record (a crash mid-write)"),
        ],
    );
    s["properties"]["meta"]["additionalProperties"] = json!({ "type": "string" });
    s
}

fn reading_schema() -> Value {
    object_schema(
        "cartpend.Reading",
        &[
            f("sensor_seq", "integer", "the rig's sample sequence number"),
            f("rig_time_s", "number", "the rig's sample time, s from the log's first sample"),
            f("x_m", "number", "cart position, m (converted from the encoder)"),
            f("x_dot_m_s", "number", "cart velocity, m/s (filtered difference)"),
            f("theta_rad", "number", "pendulum angle from upright, rad (from the potentiometer)"),
            f("theta_dot_rad_s", "number", "pendulum angular velocity, rad/s"),
            f("encoder_counts", "integer", "raw encoder count"),
            f("adc_code", "integer", "raw potentiometer ADC code"),
            f("amp_readback_code", "integer", "the amplifier's monitor output over the period, set-point codes"),
            f("status", "integer", "status bits: 1 enabled, 2 watchdog, 4 soft limit, 8 rail end, 16 fault, 32768 simulated"),
            f("fault", "integer", "fault code (0 none, 1 watchdog, 2 soft limit, 3 rail end, 4 sensor, 5 amplifier, 6 bad frame, 7 emergency stop)"),
            f("frame_age_us", "number", "arrival of the frame to the host cycle's wake-up, us"),
            f("acted", "boolean", "the host cycle acted on this sample (false: an older frame drained in the same cycle)"),
        ],
    )
}

fn reading(r: &Record, t0_us: u64) -> Value {
    let [x, xd, th, thd] = r.obs;
    json!({
        "sensor_seq": r.sensor_seq, "rig_time_s": rig_s(r, t0_us),
        "x_m": x, "x_dot_m_s": xd, "theta_rad": th, "theta_dot_rad_s": thd,
        "encoder_counts": r.encoder_counts, "adc_code": r.adc_code, "amp_readback_code": r.amp_readback_code,
        "status": r.status, "fault": r.fault, "frame_age_us": r.frame_age_us, "acted": r.has(flags::CYCLE),
    })
}

fn rig_s(r: &Record, t0_us: u64) -> f64 {
    (r.rig_time_us as f64 - t0_us as f64) * 1e-6
}

fn latched_schema(u: &Units) -> Value {
    object_schema(
        "cartpend.LatchedCommand",
        &[
            f("sensor_seq", "integer", "the sample that reported it"),
            f("rig_time_s", "number", "the rig's sample time, s from the log's first sample"),
            (u.field("latched_command"), "number", format!("the set-point the rig latched at this sample, {}", u.unit())),
            f("latched_set_point_code", "integer", "the latched set-point, amplifier codes"),
            f("latched_command_seq", "integer", "sequence number of the command frame latched (0: none)"),
            f("motor_enabled", "boolean", "the rig drives the motor"),
        ],
    )
}

fn latched(r: &Record, u: &Units, t0_us: u64) -> Value {
    let mut m = Map::new();
    m.insert("sensor_seq".into(), json!(r.sensor_seq));
    m.insert("rig_time_s".into(), json!(rig_s(r, t0_us)));
    m.insert(u.field("latched_command"), json!(r.latched_set_point_code as f64 * u.per_code));
    m.insert("latched_set_point_code".into(), json!(r.latched_set_point_code));
    m.insert("latched_command_seq".into(), json!(r.latched_command_seq));
    m.insert("motor_enabled".into(), json!(r.status & status::ENABLED != 0));
    Value::Object(m)
}

fn command_schema(u: &Units) -> Value {
    object_schema(
        "cartpend.Command",
        &[
            f("cycle", "integer", "host cycle index since the run started"),
            f("host_time_s", "number", "the cycle's scheduled start, s since the run started"),
            (u.field("command"), "number", format!("the command sent, after the limit clamp, {}", u.unit())),
            f("set_point_code", "integer", "the command sent, amplifier codes"),
            f("command_seq", "integer", "the command frame's sequence number"),
            f("period_error_us", "number", "wake-up minus scheduled start, us"),
            f("compute_us", "number", "wake-up to command sent, us"),
            f("deadline_missed", "boolean", "the cycle missed its deadline"),
            f("stop", "boolean", "the stop cycle: command zero, motor disabled"),
        ],
    )
}

fn command(r: &Record, u: &Units) -> Value {
    let mut m = Map::new();
    m.insert("cycle".into(), json!(r.cycle));
    m.insert("host_time_s".into(), json!(r.t_s));
    m.insert(u.field("command"), json!(r.command));
    m.insert("set_point_code".into(), json!(r.set_point_code));
    m.insert("command_seq".into(), json!(r.command_seq));
    m.insert("period_error_us".into(), json!(r.period_error_us));
    m.insert("compute_us".into(), json!(r.compute_us));
    m.insert("deadline_missed".into(), json!(r.has(flags::MISSED)));
    m.insert("stop".into(), json!(r.has(flags::STOP)));
    Value::Object(m)
}

fn truth_schema(u: &Units) -> Value {
    object_schema(
        "cartpend.TrueState",
        &[
            f("sensor_seq", "integer", "the sample the rig sent at this tick"),
            f("tick", "integer", "the virtual rig's tick"),
            f("rig_time_s", "number", "the virtual rig's time, s since its episode started"),
            f("x_m", "number", "true cart position, m"),
            f("x_dot_m_s", "number", "true cart velocity, m/s"),
            f("theta_rad", "number", "true pendulum angle from upright, rad"),
            f("theta_dot_rad_s", "number", "true pendulum angular velocity, rad/s"),
            (u.field("latched_command"), "number", format!("the command that drove the simulator over the tick, {}", u.unit())),
        ],
    )
}

fn true_state(t: &TruthRow, u: &Units) -> Value {
    let [x, xd, th, thd] = t.state;
    let mut m = Map::new();
    m.insert("sensor_seq".into(), json!(t.sensor_seq()));
    m.insert("tick".into(), json!(t.tick));
    m.insert("rig_time_s".into(), json!(t.rig_time_s));
    for (k, v) in [("x_m", x), ("x_dot_m_s", xd), ("theta_rad", th), ("theta_dot_rad_s", thd)] {
        m.insert(k.into(), json!(v));
    }
    m.insert(u.field("latched_command"), json!(t.latched_command));
    Value::Object(m)
}

/// Foxglove's `foxglove.Log` schema (its Log panel), as JSON.
fn log_schema() -> Value {
    json!({
        "$schema": "http://json-schema.org/draft-07/schema#",
        "title": "foxglove.Log",
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": { "type": "object", "title": "time", "properties": { "sec": { "type": "integer", "minimum": 0 }, "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } } },
            "level": { "type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal", "enum": [0, 1, 2, 3, 4, 5] },
            "message": { "type": "string" },
            "name": { "type": "string", "description": "process or node name" },
            "file": { "type": "string" },
            "line": { "type": "integer", "minimum": 0 }
        },
        "required": ["timestamp", "level", "message", "name", "file", "line"]
    })
}

/// `foxglove.Log` levels.
pub mod level {
    pub const INFO: u8 = 2;
    pub const WARNING: u8 = 3;
    pub const ERROR: u8 = 4;
}

/// One event of a run, as the Log panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub t_ns: u64,
    pub level: u8,
    pub message: String,
}

impl Event {
    fn to_json(&self) -> Value {
        let (sec, nsec) = (self.t_ns / 1_000_000_000, self.t_ns % 1_000_000_000);
        json!({ "timestamp": { "sec": sec, "nsec": nsec }, "level": self.level, "message": self.message, "name": "cartpend-rig", "file": "", "line": 0 })
    }
}

/// Status bits worth an event when they change, with what they mean.
const STATUS_EVENTS: [(u16, &str, u8); 5] = [
    (status::ENABLED, "motor enabled", level::INFO),
    (status::WATCHDOG, "rig watchdog fired (no command for 3 periods, output zeroed)", level::WARNING),
    (status::SOFT_LIMIT, "soft-limit switch cuts the motor", level::WARNING),
    (status::RAIL_END, "cart at a rail end", level::ERROR),
    (status::FAULT, "rig fault latched", level::ERROR),
];

/// The run's events, in time order: its start, status changes, faults,
/// lost sensor frames, runs of missed deadlines, the stop, and a log that
/// ends without one.
pub fn events(log: &LogContents) -> Vec<Event> {
    let mut ev = Vec::new();
    let at = |r: &Record| host_ns(r.t_s);
    let m = |k: &str| log.meta.get(k).map_or("?", String::as_str);
    ev.push(Event {
        t_ns: 0,
        level: level::INFO,
        message: format!("run: policy {} on {} (profile {}, {} drive), {} s", m("policy"), m("rig"), m("profile"), m("actuation"), m("seconds")),
    });
    let mut prev: Option<&Record> = None;
    let mut missed_from: Option<&Record> = None;
    for r in &log.records {
        if r.has(flags::FRESH) {
            sample_events(&mut ev, prev, r);
            prev = Some(r);
        }
        if r.has(flags::CYCLE) {
            match (r.has(flags::MISSED), missed_from) {
                (true, None) => missed_from = Some(r),
                (false, Some(first)) => {
                    ev.push(missed_event(first, r.cycle - first.cycle));
                    missed_from = None;
                }
                _ => {}
            }
            if r.has(flags::STOP) {
                ev.push(Event { t_ns: at(r), level: level::WARNING, message: format!("stop at cycle {}: command {}, motor disabled", r.cycle, r.command) });
            }
        }
    }
    if let (Some(first), Some(last)) = (missed_from, log.records.iter().rev().find(|r| r.has(flags::CYCLE))) {
        ev.push(missed_event(first, last.cycle - first.cycle + 1));
    }
    end_events(&mut ev, log);
    ev.sort_by_key(|e| e.t_ns);
    ev
}

fn missed_event(first: &Record, n: u64) -> Event {
    Event { t_ns: host_ns(first.t_s), level: level::WARNING, message: format!("{n} deadline(s) missed from cycle {}", first.cycle) }
}

/// Events of a sample against the one before: status bits, fault code, lost frames.
fn sample_events(ev: &mut Vec<Event>, prev: Option<&Record>, r: &Record) {
    let t_ns = host_ns(r.t_s);
    let before = prev.map_or(0, |p| p.status);
    for (bit, what, lvl) in STATUS_EVENTS {
        let (was, is) = (before & bit != 0, r.status & bit != 0);
        if was != is {
            let (lvl, message) = if is { (lvl, what.to_string()) } else { (level::INFO, format!("no longer: {what}")) };
            ev.push(Event { t_ns, level: lvl, message });
        }
    }
    if r.fault != 0 && prev.map_or(true, |p| p.fault != r.fault) {
        ev.push(Event { t_ns, level: level::ERROR, message: format!("rig fault: {:?} (code {})", FaultCode::from_u8(r.fault), r.fault) });
    }
    if let Some(p) = prev {
        // Across a wrap too (0 is never sent: u32::MAX to 1 loses none).
        let gap = seq_steps(p.sensor_seq, r.sensor_seq);
        if gap > 1 {
            let (first, last) = (next_seq(p.sensor_seq), prev_seq(r.sensor_seq));
            ev.push(Event { t_ns, level: level::WARNING, message: format!("{} sensor frame(s) lost (seq {first} to {last})", gap - 1) });
        }
    }
}

/// A log without a stop record, and what the reader skipped.
fn end_events(ev: &mut Vec<Event>, log: &LogContents) {
    let end_ns = log.records.last().map_or(0, |r| host_ns(r.t_s));
    if !log.records.iter().any(|r| r.has(flags::STOP)) {
        ev.push(Event { t_ns: end_ns, level: level::ERROR, message: "the log ends without a stop record (the host was killed, or the log was cut)".into() });
    }
    if log.corrupt > 0 || log.torn_bytes > 0 {
        ev.push(Event {
            t_ns: end_ns,
            level: level::WARNING,
            message: format!("the log had {} corrupt record(s) (skipped) and {} torn byte(s) at its end", log.corrupt, log.torn_bytes),
        });
    }
}

/// The sequence number after `s` (0 is never sent).
fn next_seq(s: u32) -> u32 {
    s.checked_add(1).unwrap_or(1)
}

/// The sequence number before `s` (0 is never sent).
fn prev_seq(s: u32) -> u32 {
    if s <= 1 {
        u32::MAX
    } else {
        s - 1
    }
}
