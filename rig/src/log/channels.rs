//! The channels a run is shown on in Foxglove, written once for both ways
//! it gets there: the MCAP export of a log (`log export --mcap`,
//! [`crate::log::mcap`]) and the live stream of a deployment (`deploy
//! --live`, [`crate::live`]). Same topics, same JSON schemas, same message
//! for the same record, so a Foxglove layout made on one works on the other.
//!
//! | topic | one message per | schema |
//! |---|---|---|
//! | `/rig/reading` | sensor frame received | `cartpend.Reading` |
//! | `/rig/latched_command` | sensor frame received: the command the rig latched | `cartpend.LatchedCommand` |
//! | `/host/command` | host cycle: the command sent | `cartpend.Command` |
//! | `/sim/true_state` | virtual rig tick the log's readings came from (export with `--truth` only) | `cartpend.TrueState` |
//! | `/events` | stop, status change, fault, lost frames, missed deadlines, end | `foxglove.Log` |
//! | `/run/meta` | once, at 0 | `cartpend.RunMeta` |
//!
//! Log time = the host cycle's scheduled time since the run started, which
//! is what orders a run; the rig's own clock is a field. Commands are in
//! the drive's units: fields end in `_a` (current drive) or `_v`.


use serde_json::{json, Map, Value};

use crate::error::{Error, Result};
use crate::link::frames::status;
use crate::log::file::Meta;
use crate::log::record::{flags, Record};
use crate::log::truth::TruthRow;

/// Topics, in the order of the table above.
pub const TOPIC_READING: &str = "/rig/reading";
pub const TOPIC_LATCHED: &str = "/rig/latched_command";
pub const TOPIC_COMMAND: &str = "/host/command";
pub const TOPIC_TRUTH: &str = "/sim/true_state";
pub const TOPIC_EVENTS: &str = "/events";
pub const TOPIC_META: &str = "/run/meta";
/// Every channel's message encoding, and its schemas'.
pub const MESSAGE_ENCODING: &str = "json";
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// One channel: its topic, its schema's name and the JSON schema.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSpec {
    pub topic: &'static str,
    pub schema_name: &'static str,
    pub schema: Value,
}

/// The channels of a run on drive `units`, in the order they are
/// advertised (`with_truth`: the virtual rig's true states too).
pub fn channels(units: &Units, with_truth: bool) -> Vec<ChannelSpec> {
    let c = |topic, schema_name, schema| ChannelSpec { topic, schema_name, schema };
    let mut out = vec![
        c(TOPIC_META, "cartpend.RunMeta", meta_schema()),
        c(TOPIC_READING, "cartpend.Reading", reading_schema()),
        c(TOPIC_LATCHED, "cartpend.LatchedCommand", latched_schema(units)),
        c(TOPIC_COMMAND, "cartpend.Command", command_schema(units)),
    ];
    if with_truth {
        out.push(c(TOPIC_TRUTH, "cartpend.TrueState", truth_schema(units)));
    }
    out.push(c(TOPIC_EVENTS, "foxglove.Log", log_schema()));
    out
}

/// One message: its topic, log time (ns), sequence number and JSON body.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub topic: &'static str,
    pub t_ns: u64,
    pub sequence: u32,
    pub body: Value,
}

/// The messages of one record: a sensor frame's reading and the command
/// the rig latched, a cycle's command sent. `t0_us` is the rig time of
/// the run's first sample (`rig_time_s` counts from it).
pub fn record_messages(r: &Record, units: &Units, t0_us: u64) -> Vec<Message> {
    let t_ns = host_ns(r.t_s);
    let mut out = Vec::with_capacity(3);
    if r.has(flags::FRESH) {
        let sequence = r.sensor_seq;
        out.push(Message { topic: TOPIC_READING, t_ns, sequence, body: reading(r, t0_us) });
        out.push(Message { topic: TOPIC_LATCHED, t_ns, sequence, body: latched(r, units, t0_us) });
    }
    if r.has(flags::CYCLE) {
        out.push(Message { topic: TOPIC_COMMAND, t_ns, sequence: r.cycle as u32, body: command(r, units) });
    }
    out
}

/// The `/run/meta` message: the log header's pairs and what was read.
pub fn meta_message(meta: &Meta, records: usize, corrupt_records: usize, torn_bytes: usize) -> Value {
    json!({ "meta": meta, "records": records, "corrupt_records": corrupt_records, "torn_bytes": torn_bytes })
}

/// The command units of a run's drive: the code scale and the field suffix.
#[derive(Debug, Clone, PartialEq)]
pub struct Units {
    per_code: f64,
    /// `a` (current drive, A) or `v` (voltage drive, V).
    suffix: &'static str,
}

impl Units {
    /// From the log header's pairs (`amp_units_per_code`, `actuation`),
    /// which the live stream takes from the same [`crate::host::record::run_meta`]-made header.
    pub fn of(meta: &Meta) -> Result<Units> {
        let v = meta.get("amp_units_per_code").ok_or_else(|| Error::Log("log metadata has no `amp_units_per_code`".into()))?;
        let per_code: f64 = v.parse().map_err(|e| Error::Log(format!("log metadata `amp_units_per_code` = {v}: {e}")))?;
        let suffix = match meta.get("actuation").map(String::as_str) {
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

/// Host seconds to MCAP nanoseconds (a negative or NaN time is 0).
pub fn host_ns(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * 1e9).round() as u64
    } else {
        0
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

pub fn reading(r: &Record, t0_us: u64) -> Value {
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

pub fn latched(r: &Record, u: &Units, t0_us: u64) -> Value {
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

pub fn command(r: &Record, u: &Units) -> Value {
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

pub fn true_state(t: &TruthRow, u: &Units) -> Value {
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
