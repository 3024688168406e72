//! The run log: append-only, fixed-size binary records, each with its own
//! CRC, written by a thread of its own that hands each record to the OS as
//! soon as it is queued (a `kill -9` loses only what is still queued, well
//! under a period), with an `fsync` every [`FLUSH_INTERVAL`] against power loss.
//!
//! Layout: the file header (`CPRIGLG1`, record length, metadata length,
//! metadata as `key=value` lines, CRC-32 of the metadata), then records of
//! [`RECORD_LEN`] bytes. The reader takes every complete record whose CRC
//! holds and ignores a torn last one.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::{Error, Result};

const MAGIC: &[u8; 8] = b"CPRIGLG1";
/// Bytes per record, CRC included.
pub const RECORD_LEN: usize = 120;
/// Interval of the `fsync` that makes written records survive a power loss.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(500);
const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Record flag bits.
pub mod flags {
    /// The record carries a sensor frame received since the previous record.
    pub const FRESH: u8 = 1 << 0;
    /// A host cycle (the loop ran, the policy was asked or the command held).
    /// Without it, the record is an older frame drained in the same cycle as
    /// a newer one: logged so that no sample is lost, but not acted upon.
    pub const CYCLE: u8 = 1 << 1;
    /// The cycle missed its deadline.
    pub const MISSED: u8 = 1 << 2;
    /// The stop cycle: the command is zero and the motor disabled.
    pub const STOP: u8 = 1 << 3;
}

/// One cycle (or one drained sensor frame) of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    /// Host cycle index since the run started.
    pub cycle: u64,
    /// Host time of the cycle's scheduled start, s since the run started.
    pub t_s: f64,
    pub flags: u8,
    // The sensor frame (the last one received if not FRESH).
    pub sensor_seq: u32,
    pub rig_time_us: u64,
    pub encoder_counts: i32,
    pub adc_code: i32,
    pub amp_readback_code: i32,
    pub latched_set_point_code: i32,
    pub latched_command_seq: u32,
    pub status: u16,
    pub fault: u8,
    /// Converted observation `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
    pub obs: [f64; 4],
    /// Command sent, after the limit clamp and coding (A or V).
    pub command: f64,
    pub set_point_code: i32,
    pub command_seq: u32,
    /// Wake-up minus scheduled start, us.
    pub period_error_us: f32,
    /// Wake-up to command sent, us.
    pub compute_us: f32,
    /// Arrival of the sensor frame to the cycle's wake-up, us.
    pub frame_age_us: f32,
}

impl Record {
    pub fn has(&self, flag: u8) -> bool {
        self.flags & flag != 0
    }

    pub fn to_bytes(&self) -> [u8; RECORD_LEN] {
        let mut b = [0u8; RECORD_LEN];
        let mut w = Cursor { b: &mut b, i: 0 };
        w.put(&self.cycle.to_le_bytes());
        w.put(&self.t_s.to_le_bytes());
        w.put(&[self.flags, self.fault]);
        w.put(&self.status.to_le_bytes());
        w.put(&self.sensor_seq.to_le_bytes());
        w.put(&self.rig_time_us.to_le_bytes());
        w.put(&self.encoder_counts.to_le_bytes());
        w.put(&self.adc_code.to_le_bytes());
        w.put(&self.amp_readback_code.to_le_bytes());
        w.put(&self.latched_set_point_code.to_le_bytes());
        w.put(&self.latched_command_seq.to_le_bytes());
        for v in self.obs {
            w.put(&v.to_le_bytes());
        }
        w.put(&self.command.to_le_bytes());
        w.put(&self.set_point_code.to_le_bytes());
        w.put(&self.command_seq.to_le_bytes());
        w.put(&self.period_error_us.to_le_bytes());
        w.put(&self.compute_us.to_le_bytes());
        w.put(&self.frame_age_us.to_le_bytes());
        let crc = CRC32.checksum(&b[..RECORD_LEN - 4]);
        b[RECORD_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// `None` if the CRC does not hold.
    pub fn from_bytes(b: &[u8; RECORD_LEN]) -> Option<Record> {
        let crc = u32::from_le_bytes(b[RECORD_LEN - 4..].try_into().ok()?);
        if CRC32.checksum(&b[..RECORD_LEN - 4]) != crc {
            return None;
        }
        let mut r = Reader { b, i: 0 };
        let mut rec = Record { cycle: u64::from_le_bytes(r.take()), t_s: f64::from_le_bytes(r.take()), ..Default::default() };
        let [fl, fa] = r.take::<2>();
        rec.flags = fl;
        rec.fault = fa;
        rec.status = u16::from_le_bytes(r.take());
        rec.sensor_seq = u32::from_le_bytes(r.take());
        rec.rig_time_us = u64::from_le_bytes(r.take());
        rec.encoder_counts = i32::from_le_bytes(r.take());
        rec.adc_code = i32::from_le_bytes(r.take());
        rec.amp_readback_code = i32::from_le_bytes(r.take());
        rec.latched_set_point_code = i32::from_le_bytes(r.take());
        rec.latched_command_seq = u32::from_le_bytes(r.take());
        for i in 0..4 {
            rec.obs[i] = f64::from_le_bytes(r.take());
        }
        rec.command = f64::from_le_bytes(r.take());
        rec.set_point_code = i32::from_le_bytes(r.take());
        rec.command_seq = u32::from_le_bytes(r.take());
        rec.period_error_us = f32::from_le_bytes(r.take());
        rec.compute_us = f32::from_le_bytes(r.take());
        rec.frame_age_us = f32::from_le_bytes(r.take());
        Some(rec)
    }
}

struct Cursor<'a> {
    b: &'a mut [u8; RECORD_LEN],
    i: usize,
}

impl Cursor<'_> {
    fn put(&mut self, v: &[u8]) {
        self.b[self.i..self.i + v.len()].copy_from_slice(v);
        self.i += v.len();
    }
}

struct Reader<'a> {
    b: &'a [u8; RECORD_LEN],
    i: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[self.i..self.i + N]);
        self.i += N;
        a
    }
}

/// Run metadata: `key=value` pairs (policy, profile, scales, period).
pub type Meta = BTreeMap<String, String>;

/// The file header: magic, record length, metadata and its CRC.
pub fn header_bytes(meta: &Meta) -> Vec<u8> {
    let text: String = meta.iter().map(|(k, v)| format!("{k}={}\n", v.replace('\n', " "))).collect();
    let mut head = Vec::new();
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&(RECORD_LEN as u32).to_le_bytes());
    head.extend_from_slice(&(text.len() as u32).to_le_bytes());
    head.extend_from_slice(text.as_bytes());
    head.extend_from_slice(&CRC32.checksum(text.as_bytes()).to_le_bytes());
    head
}

/// The bytes of a whole log, as [`LogWriter`] writes it (for in-memory runs).
pub fn encode(meta: &Meta, records: &[Record]) -> Vec<u8> {
    let mut b = header_bytes(meta);
    for r in records {
        b.extend_from_slice(&r.to_bytes());
    }
    b
}

/// Writes records on a thread of its own; the loop never waits on the disk.
pub struct LogWriter {
    tx: Option<SyncSender<Record>>,
    thread: Option<JoinHandle<io::Result<u64>>>,
    /// Records that could not be queued (the writer fell behind by > 60 s).
    pub dropped: u64,
}

impl LogWriter {
    /// Creates (truncates) `path` and writes the header at once.
    pub fn create(path: &Path, meta: &Meta) -> io::Result<LogWriter> {
        let mut file = OpenOptions::new().create(true).write(true).truncate(true).open(path)?;
        file.write_all(&header_bytes(meta))?;
        file.sync_data()?;
        // 60 s of records at 200 Hz.
        let (tx, rx) = mpsc::sync_channel::<Record>(12_000);
        // fsync on a thread of its own: under heavy disk traffic it can take
        // seconds, and the writer must not stop handing records to the OS.
        let syncer = file.try_clone()?;
        let thread = std::thread::Builder::new().name("rig-log".into()).spawn(move || {
            let mut out = BufWriter::with_capacity(64 * 1024, file);
            let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            let d = done.clone();
            let sync_thread = std::thread::Builder::new().name("rig-log-sync".into()).spawn(move || {
                while !d.load(std::sync::atomic::Ordering::Relaxed) {
                    std::thread::sleep(FLUSH_INTERVAL);
                    let _ = syncer.sync_data();
                }
            })?;
            let mut n = 0u64;
            let result = (|| -> io::Result<()> {
                loop {
                    match rx.recv_timeout(FLUSH_INTERVAL) {
                        Ok(rec) => {
                            out.write_all(&rec.to_bytes())?;
                            n += 1;
                            // Take whatever else is queued, then hand it all to the OS:
                            // once written, a record survives the process being killed.
                            while let Ok(rec) = rx.try_recv() {
                                out.write_all(&rec.to_bytes())?;
                                n += 1;
                            }
                            out.flush()?;
                        }
                        Err(RecvTimeoutError::Timeout) => {}
                        Err(RecvTimeoutError::Disconnected) => return Ok(()),
                    }
                }
            })();
            done.store(true, std::sync::atomic::Ordering::Relaxed);
            let _ = sync_thread.join();
            result?;
            out.flush()?;
            out.get_ref().sync_all()?;
            Ok(n)
        })?;
        Ok(LogWriter { tx: Some(tx), thread: Some(thread), dropped: 0 })
    }

    /// Queues one record; never blocks.
    pub fn append(&mut self, rec: Record) {
        if let Some(tx) = &self.tx {
            if tx.try_send(rec).is_err() {
                self.dropped += 1;
            }
        }
    }

    /// Flushes everything to disk; returns the number of records written.
    pub fn finish(mut self) -> io::Result<u64> {
        self.close()
    }

    fn close(&mut self) -> io::Result<u64> {
        self.tx.take();
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| io::Error::other("log writer thread panicked"))?,
            None => Ok(0),
        }
    }
}

impl Drop for LogWriter {
    fn drop(&mut self) {
        let _ = self.close();
    }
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
pub fn read(path: &Path) -> Result<LogContents> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|e| Error::io(format!("cannot read log {}", path.display()), e))?;
    parse(&bytes).map_err(|e| Error::Log(format!("log {}: {e}", path.display())))
}

/// Parses log bytes (see [`read`]).
pub fn parse(bytes: &[u8]) -> Result<LogContents> {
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

/// The CSV columns, `t,u,x,theta,x_dot,theta_dot` first (what sim-vs-real reads).
pub const CSV_HEADER: &str = "t,u,x,theta,x_dot,theta_dot,u_sent,sensor_seq,encoder_counts,adc_code,amp_readback,status,fault,cycle,acted,period_error_us,compute_us,frame_age_us,deadline_missed,stop,u_known";

/// One row per sensor sample, in sample order, at the rig's fixed rate:
/// `t` is the rig's sample time (s, from the first sample), `u` the command
/// the rig latched at the next sample, i.e. the one that drove the motor from
/// `t` to `t + Ts` (report units: A or V), `x .. theta_dot` the observation.
/// A lost sample leaves a gap in `t`. `u_sent` is what the host sent in
/// answer to this sample (empty if it did not act on it). `u_known` is 1
/// where `u` was read back from the rig's next sample, and 0 where that
/// sample was lost: `u` is then the command the host sent, which the rig
/// may have latched a period late or not at all (a replay of such a row is
/// not exact). The stop cycle without a sample of its own gets one last row
/// with the last sample's readings, `u` 0, `u_known` 0 and `stop` 1.
pub fn to_csv(log: &LogContents) -> Result<String> {
    let scale = log.meta_f64("amp_units_per_code")?;
    let mut samples: Vec<&Record> = log.records.iter().filter(|r| r.has(flags::FRESH)).collect();
    samples.sort_by_key(|r| r.sensor_seq);
    samples.dedup_by_key(|r| r.sensor_seq);
    let t0 = samples.first().map(|r| r.rig_time_us).unwrap_or(0);
    let mut s = String::with_capacity(samples.len() * 160);
    s.push_str(CSV_HEADER);
    s.push('\n');
    // The stop cycle's zero command may answer a sample, or none (timeout).
    let mut last_row: Option<(f64, &Record)> = None;
    for (i, r) in samples.iter().enumerate() {
        let next = samples.get(i + 1).filter(|n| n.sensor_seq == r.sensor_seq.wrapping_add(1));
        let acted = r.has(flags::CYCLE);
        let (u, known) = match next {
            Some(n) => (n.latched_set_point_code as f64 * scale, true),
            // The last sample, or one before a lost one: what the host sent
            // (zero on a stop).
            None if acted => (r.command, false),
            None => (f64::NAN, false),
        };
        if u.is_nan() {
            continue;
        }
        let t = (r.rig_time_us - t0) as f64 * 1e-6;
        last_row = Some((t, r));
        csv_row(&mut s, t, u, r, acted, known);
    }
    if let Some(stop) = stop_without_sample(log) {
        // The stop cycle had no fresh sample (a lost or late frame): its zero
        // command still ends the run, one row at the stop cycle's time.
        let period_s = log.meta_f64("period_s").unwrap_or(0.005);
        let t = match last_row {
            Some((t, r)) => t + ((stop.t_s - cycle_time_of(log, r)) / period_s).round().max(1.0) * period_s,
            None => 0.0,
        };
        csv_row(&mut s, t, 0.0, stop, true, false);
    }
    Ok(s)
}

/// The stop cycle's record when it carries no fresh sample (so it has no row of its own).
fn stop_without_sample(log: &LogContents) -> Option<&Record> {
    log.records.iter().rev().find(|r| r.has(flags::CYCLE)).filter(|r| r.has(flags::STOP) && !r.has(flags::FRESH))
}

/// The host time of the cycle that received sample `r`, s.
fn cycle_time_of(log: &LogContents, r: &Record) -> f64 {
    log.records.iter().find(|c| c.cycle == r.cycle && c.has(flags::CYCLE)).map_or(r.t_s, |c| c.t_s)
}

fn csv_row(s: &mut String, t: f64, u: f64, r: &Record, acted: bool, u_known: bool) {
    {
        let [x, xd, th, thd] = r.obs;
        let sent = if acted { format!("{}", r.command) } else { String::new() };
        s.push_str(&format!(
            "{t},{u},{x},{th},{xd},{thd},{sent},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.sensor_seq,
            r.encoder_counts,
            r.adc_code,
            r.amp_readback_code,
            r.status,
            r.fault,
            r.cycle,
            acted as u8,
            r.period_error_us,
            r.compute_us,
            r.frame_age_us,
            r.has(flags::MISSED) as u8,
            r.has(flags::STOP) as u8,
            u_known as u8,
        ));
    }
}
