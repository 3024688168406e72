//! A run log as an MCAP file (`cartpend-rig log export LOG --mcap OUT`), the
//! robotics log format Foxglove opens: every record of the log becomes a
//! JSON message on its channel, each channel with a JSON schema so that
//! Foxglove's Plot panel offers its numeric fields and the Raw Message panel
//! names them; the events are `foxglove.Log` messages for its Log panel.
//! The channels, schemas and messages are [`crate::log::channels`]' (the
//! live stream's too); the events [`crate::log::events`]'.
//!
//! The run metadata is also the file's `cartpend.run` metadata record.

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::path::Path;

use serde_json::Value;

use crate::error::{Error, Result};
use crate::log::channels::{channels, meta_message, record_messages, true_state, Units, MESSAGE_ENCODING, SCHEMA_ENCODING, TOPIC_EVENTS, TOPIC_LATCHED, TOPIC_META, TOPIC_TRUTH};
use crate::log::events::events;
use crate::log::file::LogContents;
use crate::log::output::write_new_file;
use crate::log::record::flags;
use crate::log::truth::TruthRow;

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
    let units = Units::of(&log.meta)?;
    let opts = ::mcap::WriteOptions::new().compression(Some(::mcap::Compression::Zstd)).profile("").library(format!("cartpend-rig {}", env!("CARGO_PKG_VERSION")));
    let mut out = Out { w: opts.create(w).map_err(mcap_error)?, channels: BTreeMap::new(), summary: McapSummary::default() };
    for c in channels(&units, truth.is_some()) {
        out.channel(c.topic, c.schema_name, &c.schema)?;
    }
    let meta: BTreeMap<String, String> = run_metadata(log);
    out.w.write_metadata(&::mcap::records::Metadata { name: METADATA_NAME.into(), metadata: meta.clone() }).map_err(mcap_error)?;
    out.message(TOPIC_META, 0, 0, &meta_message(&meta, log.records.len(), log.corrupt, log.torn_bytes))?;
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
        for m in record_messages(r, units, t0_us) {
            out.message(m.topic, m.t_ns, m.sequence, &m.body)?;
            // The true state follows the reading it belongs to.
            if let (TOPIC_LATCHED, Some(t)) = (m.topic, by_seq.get(&m.sequence)) {
                out.message(TOPIC_TRUTH, m.t_ns, m.sequence, &true_state(t, units))?;
            }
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

fn mcap_error(e: ::mcap::McapError) -> Error {
    Error::Log(format!("MCAP: {e}"))
}

/// An MCAP writer and the ids of its channels.
struct Out<W: Write + Seek> {
    w: ::mcap::Writer<W>,
    channels: BTreeMap<&'static str, u16>,
    summary: McapSummary,
}

impl<W: Write + Seek> Out<W> {
    fn channel(&mut self, topic: &'static str, schema_name: &str, schema: &Value) -> Result<()> {
        let sid = self.w.add_schema(schema_name, SCHEMA_ENCODING, schema.to_string().as_bytes()).map_err(mcap_error)?;
        let cid = self.w.add_channel(sid, topic, MESSAGE_ENCODING, &BTreeMap::new()).map_err(mcap_error)?;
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
