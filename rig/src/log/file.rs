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
    /// Records whose CRC failed (skipped).
    pub corrupt: usize,
    /// Bytes of a torn last record (a crash mid-write).
    pub torn_bytes: usize,
}

impl LogContents {
    /// A metadata value parsed as a number.
    pub fn meta_f64(&self, key: &str) -> Result<f64> {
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

/// Parses log bytes (see [`read_log`]).
pub fn parse_log(bytes: &[u8]) -> Result<LogContents> {
    let corrupt = |m: &str| Error::Log(m.into());
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        return Err(corrupt("not a cartpend rig log (no CPRIGLG1 header)"));
    }
    let rec_len = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let meta_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    if rec_len != RECORD_LEN {
        return Err(Error::Log(format!("record length {rec_len}, this reader knows {RECORD_LEN}")));
    }
    let meta_end = 16usize.checked_add(meta_len).filter(|&e| e + 4 <= bytes.len()).ok_or_else(|| corrupt("header is truncated"))?;
    let text = &bytes[16..meta_end];
    let crc = u32::from_le_bytes(bytes[meta_end..meta_end + 4].try_into().unwrap());
    if CRC32.checksum(text) != crc {
        return Err(corrupt("header metadata fails its CRC"));
    }
    let meta = String::from_utf8_lossy(text)
        .lines()
        .filter_map(|l| l.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())))
        .collect();
    let body = &bytes[meta_end + 4..];
    let mut out = LogContents { meta, ..Default::default() };
    let chunks = body.chunks_exact(RECORD_LEN);
    out.torn_bytes = chunks.remainder().len();
    for c in chunks {
        match Record::from_bytes(c.try_into().unwrap()) {
            Some(r) => out.records.push(r),
            None => out.corrupt += 1,
        }
    }
    Ok(out)
}
