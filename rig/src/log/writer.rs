//! The log's writer: records are handed to a thread of its own, so that
//! the loop never waits on the disk, and from there to the OS at once.
//!
//! Nothing is destroyed by accident: the log is written beside its target
//! (`.NAME.tmp-PID-N`) and renamed over it when the first record comes, so
//! a run that never started (a dead port, a refused key) leaves an earlier
//! log of that name as it was. A write error, or a disk too full to
//! reserve the next stretch of the log, is reported through
//! [`LogWriter::failure`]; the loop then stops the run safely, and the
//! space reserved ahead still takes its stop record. One writer per log:
//! each holds a [`LogClaim`] on its target until the log is complete.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use crate::log::claim::LogClaim;
use crate::log::file::{log_header_bytes, Meta};
use crate::log::record::{Record, RECORD_LEN};

/// Interval of the `fsync` that makes written records survive a power loss.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(500);

/// Disk space the writer keeps reserved ahead of the records written, bytes:
/// 10 s of records at 200 Hz. When the disk cannot give the next stretch,
/// the run stops while this one still holds what the stop writes.
pub const RESERVE_AHEAD: u64 = 2000 * RECORD_LEN as u64;

/// The first failure of the log, shared between the writer thread and the loop.
type Failure = Arc<Mutex<Option<String>>>;

/// Writes records on a thread of its own; the loop never waits on the disk.
pub struct LogWriter {
    tx: Option<SyncSender<Record>>,
    thread: Option<JoinHandle<io::Result<u64>>>,
    failure: Failure,
    failed: Arc<AtomicBool>,
    /// Records handed to the OS so far.
    written: Arc<AtomicU64>,
    /// Records that could not be queued (the writer fell behind by > 60 s,
    /// or stopped on an error).
    pub dropped: u64,
    /// The claim on the target's name, released once the log is complete.
    _claim: Option<Arc<LogClaim>>,
}

/// Where the records go, and how the file is made visible.
struct Target {
    out: Box<dyn Write + Send>,
    /// The file itself, for its reservations and syncs (`None`: not a file).
    file: Option<File>,
    /// Renamed from the first to the second at the first record.
    publish: Option<(PathBuf, PathBuf)>,
}

impl LogWriter {
    /// Writes the log to `path`: the header at once (beside it, under a
    /// temporary name), renamed over `path` at the first record.
    /// Refused while another writer holds the name (see [`LogClaim`]).
    pub fn create(path: &Path, meta: &Meta) -> io::Result<LogWriter> {
        let claim = LogClaim::try_take(path)?
            .ok_or_else(|| io::Error::new(io::ErrorKind::ResourceBusy, "another run is writing this log"))?;
        LogWriter::create_claimed(Arc::new(claim), meta)
    }

    /// [`LogWriter::create`] on the log `claim` holds (taken before the run
    /// connected, so that a second run is refused before it drives the rig).
    pub fn create_claimed(claim: Arc<LogClaim>, meta: &Meta) -> io::Result<LogWriter> {
        let path = claim.path().to_path_buf();
        let path = path.as_path();
        let tmp = temporary_beside(path);
        let file = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let started = (|| {
            let syncer = file.try_clone()?;
            let target = Target { out: Box::new(file), file: Some(syncer), publish: Some((tmp.clone(), path.to_path_buf())) };
            let mut w = LogWriter::start(target, meta)?;
            w._claim = Some(claim.clone());
            Ok(w)
        })();
        if started.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        started
    }

    /// Writes the log to `out` (no reservation, no rename): for sinks that
    /// are not a log file of their own, and for tests of the error paths.
    pub fn to_writer(out: Box<dyn Write + Send>, meta: &Meta) -> io::Result<LogWriter> {
        LogWriter::start(Target { out, file: None, publish: None }, meta)
    }

    fn start(mut target: Target, meta: &Meta) -> io::Result<LogWriter> {
        let header = log_header_bytes(meta);
        target.out.write_all(&header)?;
        target.out.flush()?;
        if let Some(f) = &target.file {
            f.sync_data()?;
        }
        // 60 s of records at 200 Hz.
        let (tx, rx) = mpsc::sync_channel::<Record>(12_000);
        let failure: Failure = Arc::new(Mutex::new(None));
        let failed = Arc::new(AtomicBool::new(false));
        let written = Arc::new(AtomicU64::new(0));
        let (fl, fd, n) = (failure.clone(), failed.clone(), written.clone());
        let thread = std::thread::Builder::new()
            .name("rig-log".into())
            .spawn(move || write_records(target, header.len() as u64, rx, &n, &Reporter { failure: fl, failed: fd }))?;
        Ok(LogWriter { tx: Some(tx), thread: Some(thread), failure, failed, written, dropped: 0, _claim: None })
    }

    /// Queues one record; never blocks.
    pub fn append(&mut self, rec: Record) {
        if let Some(tx) = &self.tx {
            if tx.try_send(rec).is_err() {
                self.dropped += 1;
            }
        }
    }

    /// Why the log cannot go on (a write error, the disk full), once it
    /// happened; cheap enough to ask every cycle.
    pub fn failure(&self) -> Option<String> {
        if !self.failed.load(Ordering::Acquire) {
            return None;
        }
        self.failure.lock().ok().and_then(|f| f.clone())
    }

    /// Flushes everything to disk; returns the number of records written.
    /// A log that never got a record is removed (its target left as it
    /// was); a failed one is an error saying why.
    pub fn finish(mut self) -> io::Result<u64> {
        self.close()
    }

    /// [`LogWriter::finish`], with the records written also when it failed.
    pub fn finish_counted(mut self) -> (u64, io::Result<u64>) {
        let r = self.close();
        (self.written.load(Ordering::Relaxed), r)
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

/// The writer thread's way to say the log failed.
struct Reporter {
    failure: Failure,
    failed: Arc<AtomicBool>,
}

impl Reporter {
    fn report(&self, why: String) {
        if let Ok(mut f) = self.failure.lock() {
            f.get_or_insert(why);
        }
        self.failed.store(true, Ordering::Release);
    }
}

/// The writer thread: records to the OS as they come, a sync every
/// [`FLUSH_INTERVAL`] (on a thread of its own: under heavy disk traffic it
/// can take seconds), space reserved ahead; the count written.
fn write_records(target: Target, header_len: u64, rx: Receiver<Record>, n: &AtomicU64, rep: &Reporter) -> io::Result<u64> {
    let Target { out, file, mut publish } = target;
    let done = Arc::new(AtomicBool::new(false));
    let sync_thread = file.as_ref().map(|f| f.try_clone()).transpose()?.map(|syncer| {
        let d = done.clone();
        std::thread::Builder::new().name("rig-log-sync".into()).spawn(move || {
            while !d.load(Ordering::Relaxed) {
                std::thread::sleep(FLUSH_INTERVAL);
                let _ = syncer.sync_data();
            }
        })
    });
    let sync_thread = sync_thread.transpose()?;
    let mut out = BufWriter::with_capacity(64 * 1024, out);
    let mut reserve = Reserve::new(file.as_ref(), header_len);
    let result = (|| -> io::Result<()> {
        loop {
            match rx.recv_timeout(FLUSH_INTERVAL) {
                Ok(rec) => {
                    if let Some((tmp, path)) = publish.take() {
                        std::fs::rename(&tmp, &path).map_err(|e| io::Error::new(e.kind(), format!("cannot rename {} to {}: {e}", tmp.display(), path.display())))?;
                    }
                    // Take whatever else is queued, then hand it all to the OS:
                    // once written, a record survives the process being killed.
                    for rec in std::iter::once(rec).chain(std::iter::from_fn(|| rx.try_recv().ok())) {
                        if let Err(why) = reserve.ahead() {
                            rep.report(why); // the run stops; the reserved stretch takes the rest
                        }
                        out.write_all(&rec.to_bytes())?;
                        n.fetch_add(1, Ordering::Relaxed);
                    }
                    out.flush()?;
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return Ok(()),
            }
        }
    })();
    let failed = |e: io::Error| {
        let why = format!("log write failed after {} records: {e}", n.load(Ordering::Relaxed));
        rep.report(why.clone()); // at once: the loop stops on it
        io::Error::new(e.kind(), why)
    };
    let result = result.map_err(failed);
    done.store(true, Ordering::Relaxed);
    if let Some(t) = sync_thread {
        let _ = t.join();
    }
    let finished = result.and_then(|_| {
        out.flush().and_then(|_| file.as_ref().map_or(Ok(()), |f| f.sync_all())).map_err(failed)
    });
    if let Some((tmp, _)) = publish {
        // Never got a record: the run did not start; the target stays as it was.
        let _ = std::fs::remove_file(tmp);
    }
    finished.map(|_| n.load(Ordering::Relaxed))
}

/// The space reserved ahead of the records (`fallocate` keeping the size:
/// the file never shows unwritten bytes). Filesystems that cannot reserve
/// are written without it.
struct Reserve {
    fd: Option<i32>,
    written: u64,
    reserved: u64,
}

impl Reserve {
    fn new(file: Option<&File>, header_len: u64) -> Reserve {
        Reserve { fd: file.map(|f| f.as_raw_fd()), written: header_len, reserved: header_len }
    }

    /// Counts one record; reserves the next stretch when the reserved one
    /// runs short. An error says the disk is too full to go on.
    fn ahead(&mut self) -> Result<(), String> {
        self.written += RECORD_LEN as u64;
        let Some(fd) = self.fd else { return Ok(()) };
        if self.reserved >= self.written + RESERVE_AHEAD / 2 {
            return Ok(());
        }
        let (from, len) = (self.reserved, self.written + RESERVE_AHEAD - self.reserved);
        // SAFETY: `fd` is the log file's, open for the writer thread's life.
        let r = unsafe { libc::fallocate(fd, libc::FALLOC_FL_KEEP_SIZE, from as libc::off_t, len as libc::off_t) };
        if r == 0 {
            self.reserved += len;
            return Ok(());
        }
        let e = io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::ENOSPC) | Some(libc::EDQUOT) | Some(libc::EFBIG) => {
                self.fd = None; // one report; the stretch left takes the stop
                Err(format!("the log's disk is full: cannot reserve the next {len} bytes ({e}); {} bytes still reserved", self.reserved.saturating_sub(self.written)))
            }
            _ => {
                self.fd = None; // no reservations on this filesystem
                Ok(())
            }
        }
    }
}

/// `DIR/.NAME.tmp-PID-N`: in the target's directory, so that the rename
/// is atomic; N tells apart the logs one process writes at once.
fn temporary_beside(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "log".into());
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.tmp-{}-{n}", std::process::id()))
}
