//! Writing an export (CSV, MCAP) so that nothing is destroyed by accident:
//! the output must not be one of the inputs, its directory must exist, and
//! the file appears whole or not at all (written beside it under a
//! temporary name, synced, then renamed over it), so a failed export leaves
//! an earlier file of that name as it was.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Writes `out` (the value of option `option`, e.g. `--mcap`) by `write`,
/// refusing an output that is one of `inputs` or lies in a missing directory.
pub fn write_new_file<F>(option: &str, out: &Path, inputs: &[&Path], write: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> Result<()>,
{
    check_output(option, out, inputs)?;
    let tmp = temporary_beside(out);
    let written = (|| -> Result<()> {
        let file = File::create(&tmp).map_err(|e| Error::io(format!("{option} {}: cannot create {}", out.display(), tmp.display()), e))?;
        let mut w = BufWriter::with_capacity(1 << 20, file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| Error::io(format!("{option} {}", out.display()), e.into_error()))?;
        file.sync_all().map_err(|e| Error::io(format!("{option} {}", out.display()), e))?;
        std::fs::rename(&tmp, out).map_err(|e| Error::io(format!("{option} {}: cannot rename {} to it", out.display(), tmp.display()), e))
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// The output's directory exists, and the output is none of the inputs
/// (the same file under another name, a hard or symbolic link, counts).
pub fn check_output(option: &str, out: &Path, inputs: &[&Path]) -> Result<()> {
    let dir = match out.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::config(format!("{option} {}", out.display()), format!("directory {} does not exist", dir.display())));
    }
    if out.is_dir() {
        return Err(Error::config(format!("{option} {}", out.display()), "is a directory; give a file name"));
    }
    if let Ok(o) = std::fs::metadata(out) {
        for input in inputs {
            if let Ok(i) = std::fs::metadata(input) {
                if (o.dev(), o.ino()) == (i.dev(), i.ino()) {
                    return Err(Error::config(
                        format!("{option} {}", out.display()),
                        format!("is the input {}: writing it would destroy it; give another file", input.display()),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// A run log's target (the value of `option`, e.g. `--log`): none of
/// `inputs` (by any path, links too), a regular file or none yet (a FIFO
/// would hang the open, a device is no log), in a directory that exists and
/// takes a new file: all checked before the run starts, so that a start-up
/// never homes the cart for a log it then cannot write.
pub fn check_log_target(option: &str, path: &Path, inputs: &[&Path]) -> Result<()> {
    check_output(option, path, inputs)?;
    let what = || format!("{option} {}", path.display());
    if let Ok(m) = std::fs::metadata(path) {
        if !m.file_type().is_file() {
            return Err(Error::config(what(), "is not a regular file (a FIFO, device or socket); give a file name"));
        }
    }
    let probe = temporary_beside(path);
    match OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(Error::io(format!("{}: cannot create a file in its directory", what()), e)),
    }
}

/// `DIR/.NAME.tmp-PID`: in the output's directory, so that the rename is atomic.
fn temporary_beside(out: &Path) -> PathBuf {
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "export".into());
    out.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// An `io::Write` error in an export, named by the option and the file.
pub fn write_error<'a>(option: &str, out: &'a Path) -> impl Fn(io::Error) -> Error + 'a {
    let option = option.to_string();
    move |e| Error::io(format!("{option} {}", out.display()), e)
}

/// Writes `bytes` through `w`, errors named as [`write_error`] names them.
pub fn put(w: &mut impl Write, bytes: &[u8], option: &str, out: &Path) -> Result<()> {
    w.write_all(bytes).map_err(write_error(option, out))
}
