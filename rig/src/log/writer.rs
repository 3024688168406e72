//! The log's writer: records are handed to a thread of its own, so that
//! the loop never waits on the disk, and from there to the OS at once.

use std::fs::OpenOptions;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::log::file::{log_header_bytes, Meta};
use crate::log::record::Record;

/// Interval of the `fsync` that makes written records survive a power loss.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(500);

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
        file.write_all(&log_header_bytes(meta))?;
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
