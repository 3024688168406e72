//! A claim on a run log's name, so that two runs never write one log.
//!
//! The writer publishes a log by renaming its temporary file over the
//! target (see [`crate::log::writer`]): two deploys given the same `--log`
//! would each rename theirs over it, each report its records, and the file
//! would hold one run (issue 34: "each reported 601 records"). A claim is an
//! exclusive `flock` on `DIR/.NAME.lock`, held from before the run connects
//! until its log is complete; a second writer of that name is refused with
//! the holder's process id. The lock goes with its process (a `kill -9`
//! leaves the lock file behind, unlocked: the next run takes it), and the
//! file is removed when the claim ends.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The exclusive right to write the log at `path`, until dropped.
#[derive(Debug)]
pub struct LogClaim {
    path: PathBuf,
    lock_path: PathBuf,
    lock: File,
}

impl LogClaim {
    /// Claims `path` (the value of `option`, e.g. `--log`), or refuses,
    /// naming the process that writes it.
    pub fn take(option: &str, path: &Path) -> Result<LogClaim> {
        match LogClaim::try_take(path) {
            Ok(Some(c)) => Ok(c),
            Ok(None) => {
                let who = holder_pid(path).map_or_else(|| "another run".to_string(), |pid| format!("another run (process {pid})"));
                Err(Error::config(
                    format!("{option} {}", path.display()),
                    format!("{who} is writing this log: two runs on one log would leave one of them; give another file, or wait for that run to end"),
                ))
            }
            Err(e) => Err(Error::io(format!("{option} {}: cannot claim {}", path.display(), lock_path(path).display()), e)),
        }
    }

    /// Claims `path`; `None` when another writer holds it.
    pub fn try_take(path: &Path) -> io::Result<Option<LogClaim>> {
        let lock_path = lock_path(path);
        loop {
            let lock = OpenOptions::new().read(true).write(true).create(true).mode(0o644).open(&lock_path)?;
            // SAFETY: `lock` is an open file for the duration of the call.
            if unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
                let e = io::Error::last_os_error();
                return if e.raw_os_error() == Some(libc::EWOULDBLOCK) { Ok(None) } else { Err(e) };
            }
            // The holder before us may have removed the file between our open
            // and our lock: then the lock is on a file nobody else sees. Again.
            let ours = lock.metadata()?;
            match std::fs::metadata(&lock_path) {
                Ok(m) if (m.dev(), m.ino()) == (ours.dev(), ours.ino()) => {
                    let mut claim = LogClaim { path: path.to_path_buf(), lock_path, lock };
                    claim.write_pid()?;
                    return Ok(Some(claim));
                }
                Ok(_) => continue,
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
                Err(e) => return Err(e),
            }
        }
    }

    /// The claimed log's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn write_pid(&mut self) -> io::Result<()> {
        self.lock.set_len(0)?;
        self.lock.rewind()?;
        writeln!(self.lock, "{}", std::process::id())
    }
}

impl Drop for LogClaim {
    fn drop(&mut self) {
        // Removed while still locked, and only if it is still ours.
        if let (Ok(m), Ok(ours)) = (std::fs::metadata(&self.lock_path), self.lock.metadata()) {
            if (m.dev(), m.ino()) == (ours.dev(), ours.ino()) {
                let _ = std::fs::remove_file(&self.lock_path);
            }
        }
    }
}

/// `DIR/.NAME.lock`: beside the log, where every writer of that name looks.
fn lock_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "log".into());
    path.with_file_name(format!(".{name}.lock"))
}

/// The process id the holder of `path`'s claim wrote, if it can be read.
fn holder_pid(path: &Path) -> Option<u32> {
    let mut text = String::new();
    File::open(lock_path(path)).ok()?.read_to_string(&mut text).ok()?;
    text.trim().parse().ok()
}
