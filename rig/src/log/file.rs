//! The run log's file: append-only, fixed-size binary records, each with its own
//! CRC, written by a thread of its own that hands each record to the OS as
//! soon as it is queued (a `kill -9` loses only what is still queued, well
//! under a period), with an `fsync` every `FLUSH_INTERVAL` against power loss.
//!
//! Layout: the file header (`CPRIGLG1`, record length, metadata length,
//! metadata as `key=value` lines, CRC-32 of the metadata), then records of
//! [`RECORD_LEN`] bytes. The reader takes every complete record whose CRC
//! holds and ignores a torn last one.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};
use crate::log::record::{Record, CRC32, RECORD_LEN};

const MAGIC: &[u8; 8] = b"CPRIGLG1";

/// Run metadata: `key=value` pairs (policy, profile, scales, period).
pub type Meta = BTreeMap<String, String>;

/// The file header: magic, record length, metadata and its CRC.
pub fn log_header_bytes(meta: &Meta) -> Vec<u8> {
    let text: String = meta.iter().map(|(k, v)| format!("{k}={}\n", v.replace('\n', " "))).collect();
    let mut head = Vec::new();
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&(RECORD_LEN as u32).to_le_bytes());
    head.extend_from_slice(&(text.len() as u32).to_le_bytes());
    head.extend_from_slice(text.as_bytes());
    head.extend_from_slice(&CRC32.checksum(text.as_bytes()).to_le_bytes());
    head
}

/// The bytes of a whole log, as the `LogWriter` writes it (for in-memory runs).
pub fn encode_log(meta: &Meta, records: &[Record]) -> Vec<u8> {
    let mut b = log_header_bytes(meta);
    for r in records {
        b.extend_from_slice(&r.to_bytes());
    }
    b
}

/// A log read back.
#[derive(Debug, Clone, Default)]
pub struct LogContents {
    pub meta: Meta,
    pub records: Vec<Record>,
    /// Records whose CRC failed, or bytes lost between records (skipped;
    /// the reader resyncs on the next record whose CRC holds).
    pub corrupt: usize,
    /// Bytes of a torn last record (a crash mid-write).
    pub torn_bytes: usize,
    /// The header's metadata failed its CRC (a damaged byte): the records
    /// are read all the same, but no value of `meta` is trusted.
    pub meta_damaged: bool,
}

impl LogContents {
    /// A metadata value parsed as a number; an error when the metadata
    /// failed its CRC (any of its values may be the damaged one).
    pub fn meta_f64(&self, key: &str) -> Result<f64> {
        if self.meta_damaged {
            return Err(Error::Log(format!(
                "the log's metadata fails its CRC (a damaged byte), so its `{key}` cannot be trusted; its {} records are intact \
                 (`cartpend-rig log info` lists them)",
                self.records.len()
            )));
        }
        let v = self.meta.get(key).ok_or_else(|| Error::Log(format!("log metadata has no `{key}`")))?;
        v.parse().map_err(|e| Error::Log(format!("log metadata `{key}` = {v}: {e}")))
    }
}

/// Reads a log, recovering every complete record.
pub fn read_log(path: &Path) -> Result<LogContents> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| Error::io(format!("cannot read log {}", path.display()), e))?;
    parse_log(&bytes).map_err(|e| Error::Log(format!("log {}: {e}", path.display())))
}

/// Parses log bytes (see [`read_log`]). A header whose metadata fails its
/// CRC (a flipped bit) marks the metadata damaged and the records are read
/// all the same, from the first whose CRC holds; a damaged or lost stretch
/// between records is skipped to the next record whose CRC holds (issue 34:
/// seven lost bytes made every record after them "corrupt").
pub fn parse_log(bytes: &[u8]) -> Result<LogContents> {
    let corrupt = |m: &str| Error::Log(m.into());
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        return Err(corrupt("not a cartpend rig log (no CPRIGLG1 header)"));
    }
    let rec_len = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let mut out = LogContents::default();
    let body_at = match header_meta(bytes) {
        Some((text, end)) => {
            if rec_len != RECORD_LEN {
                return Err(Error::Log(format!("record length {rec_len}, this reader knows {RECORD_LEN}")));
            }
            out.meta = meta_lines(text);
            end
        }
        None => {
            // The metadata (or its length) is damaged: keep what reads, trust none of it.
            out.meta_damaged = true;
            let meta_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
            out.meta = meta_lines(&bytes[16..16usize.saturating_add(meta_len).min(bytes.len())]);
            match next_record_at(bytes, 16) {
                Some(at) => at,
                None if bytes.len() < 16 + meta_len + 4 => return Err(corrupt("header is truncated")),
                None => return Err(corrupt("header metadata fails its CRC, and no record after it holds its CRC")),
            }
        }
    };
    read_records(&bytes[body_at..], &mut out);
    Ok(out)
}

/// The metadata text and where the records start, if the header's CRC holds.
fn header_meta(bytes: &[u8]) -> Option<(&[u8], usize)> {
    let meta_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let meta_end = 16usize.checked_add(meta_len).filter(|&e| e + 4 <= bytes.len())?;
    let text = &bytes[16..meta_end];
    let crc = u32::from_le_bytes(bytes[meta_end..meta_end + 4].try_into().unwrap());
    (CRC32.checksum(text) == crc).then_some((text, meta_end + 4))
}

fn meta_lines(text: &[u8]) -> Meta {
    String::from_utf8_lossy(text)
        .lines()
        .filter_map(|l| l.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())))
        .collect()
}

/// The records of `body`, resyncing past damage: a stretch that holds no
/// record is counted as the records it spans (at least one), a short last
/// one as torn bytes.
fn read_records(body: &[u8], out: &mut LogContents) {
    let mut at = 0;
    while body.len() - at >= RECORD_LEN {
        if let Some(r) = record_at(body, at) {
            out.records.push(r);
            at += RECORD_LEN;
            continue;
        }
        match next_record_at(body, at + 1) {
            Some(next) => {
                out.corrupt += (next - at).div_ceil(RECORD_LEN);
                at = next;
            }
            None => {
                // No record after it: whole records damaged, the rest torn.
                out.corrupt += (body.len() - at) / RECORD_LEN;
                at += (body.len() - at) / RECORD_LEN * RECORD_LEN;
            }
        }
    }
    out.torn_bytes = body.len() - at;
}

fn record_at(bytes: &[u8], at: usize) -> Option<Record> {
    Record::from_bytes(bytes.get(at..at + RECORD_LEN)?.try_into().ok()?)
}

/// The first offset from `from` where a record's CRC holds.
fn next_record_at(bytes: &[u8], from: usize) -> Option<usize> {
    (from..bytes.len().saturating_sub(RECORD_LEN - 1)).find(|&i| record_at(bytes, i).is_some())
}
