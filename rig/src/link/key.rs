//! The session's pre-shared key: what signs every frame (MAVLink 2's
//! message signing is the model), and the key file `cartpend-rig keygen`
//! makes. The key never leaves this module as text but in its file; what
//! is printed is its fingerprint.
//!
//! The key file holds 64 hex digits and a newline, mode 0600. One that
//! others can read is refused: whoever reads it can drive the motor.

use std::fmt;
use std::fs::{self, OpenOptions};
use std::io::Write;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use hmac::{Hmac, Mac};
use sha2::{Digest, Sha256};

use crate::error::{Error, Result};

/// Key length, bytes (SHA-256's block is 64; MAVLink's key is 32).
pub const KEY_LEN: usize = 32;
/// The truncated HMAC-SHA256 a frame carries, bytes (48 bits, as MAVLink 2).
pub const MAC_LEN: usize = 6;
/// The environment variable naming the key file (over the default place).
pub const KEY_ENV: &str = "CARTPEND_RIG_KEY";

/// A 256-bit pre-shared key.
#[derive(Clone, PartialEq, Eq)]
pub struct Key([u8; KEY_LEN]);

impl fmt::Debug for Key {
    /// The fingerprint only: a key is never printed.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({})", self.fingerprint())
    }
}

type HmacSha256 = Hmac<Sha256>;

impl Key {
    pub fn from_bytes(b: [u8; KEY_LEN]) -> Key {
        Key(b)
    }

    /// A fresh key from the operating system's random source.
    pub fn random() -> Result<Key> {
        let mut b = [0u8; KEY_LEN];
        getrandom::fill(&mut b).map_err(|e| Error::io("cannot draw a random key", std::io::Error::other(e.to_string())))?;
        Ok(Key(b))
    }

    /// The key of a simulation (`sim://`): both ends live in one process,
    /// and one seed must replay one run, so it is derived, not drawn.
    pub fn for_simulation(seed: u64) -> Key {
        let d = Sha256::new().chain_update(b"cartpend sim:// key").chain_update(seed.to_le_bytes()).finalize();
        Key(d.into())
    }

    /// The first 8 hex digits of the key's SHA-256: what both sides print,
    /// so a user sees at once whether they hold the same key.
    pub fn fingerprint(&self) -> String {
        Sha256::digest(self.0)[..4].iter().map(|b| format!("{b:02x}")).collect()
    }

    fn mac_of(&self, bytes: &[u8]) -> HmacSha256 {
        // An HMAC takes a key of any length: this cannot fail.
        let mut m = <HmacSha256 as Mac>::new_from_slice(&self.0).unwrap_or_else(|_| unreachable!("HMAC takes any key length"));
        m.update(bytes);
        m
    }

    /// The truncated HMAC-SHA256 of `bytes`.
    pub fn sign(&self, bytes: &[u8]) -> [u8; MAC_LEN] {
        let tag = self.mac_of(bytes).finalize().into_bytes();
        let mut out = [0u8; MAC_LEN];
        out.copy_from_slice(&tag[..MAC_LEN]);
        out
    }

    /// Whether `tag` is the truncated HMAC of `bytes` (compared in constant time).
    pub fn verify(&self, bytes: &[u8], tag: &[u8]) -> bool {
        self.mac_of(bytes).verify_truncated_left(tag).is_ok()
    }

    fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    fn from_hex(field: &str, s: &str) -> Result<Key> {
        let s = s.trim();
        let bad = || Error::config(field, format!("must hold {} hex digits (made by `cartpend-rig keygen`)", 2 * KEY_LEN));
        if s.len() != 2 * KEY_LEN || !s.is_ascii() {
            return Err(bad());
        }
        let mut b = [0u8; KEY_LEN];
        for (i, byte) in b.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        Ok(Key(b))
    }
}

/// Where the key lives when no `--key` is given: `$CARTPEND_RIG_KEY`, else
/// `$XDG_CONFIG_HOME/cartpend/rig.key`, else `~/.config/cartpend/rig.key`.
pub fn default_key_path() -> PathBuf {
    if let Some(p) = std::env::var_os(KEY_ENV).filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    let config = std::env::var_os("XDG_CONFIG_HOME")
        .filter(|p| !p.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".config")))
        .unwrap_or_else(|| PathBuf::from("."));
    config.join("cartpend").join("rig.key")
}

/// Reads a key file, refusing one that is not a regular file, or that its
/// group or others may read or write.
pub fn read_key_file(path: &Path) -> Result<Key> {
    let field = format!("key file {}", path.display());
    let meta = fs::metadata(path).map_err(|e| Error::io(format!("cannot read the {field} (make one with `cartpend-rig keygen`)"), e))?;
    if !meta.is_file() {
        return Err(Error::config(field, "is not a regular file"));
    }
    let mode = meta.mode() & 0o777;
    if mode & 0o077 != 0 {
        return Err(Error::config(
            field.clone(),
            format!("others may read it (mode {mode:04o}): whoever reads it can drive the motor; run chmod 600 {}", path.display()),
        ));
    }
    let text = fs::read_to_string(path).map_err(|e| Error::io(format!("cannot read the {field}"), e))?;
    Key::from_hex(&field, &text)
}

/// Writes a new random key to `path`, mode 0600, its folder made (0700)
/// if missing. An existing file is kept unless `replace`: the new key is
/// written aside and linked into place, so that two processes making the
/// default key at once end up with one key, and a failed write leaves no
/// half a key behind.
pub fn write_new_key(path: &Path, replace: bool) -> Result<Key> {
    let key = Key::random()?;
    let ctx = |what: &str| format!("cannot {what} the key file {}", path.display());
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.exists() {
            fs::create_dir_all(dir).map_err(|e| Error::io(ctx("make the folder of"), e))?;
            let _ = fs::set_permissions(dir, fs::Permissions::from_mode(0o700));
        }
    }
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    let written = (|| {
        let mut f = OpenOptions::new().write(true).create_new(true).mode(0o600).open(&tmp)?;
        writeln!(f, "{}", key.to_hex())?;
        f.sync_all()
    })();
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp);
        return Err(Error::io(ctx("write"), e));
    }
    let placed = if replace { fs::rename(&tmp, path) } else { fs::hard_link(&tmp, path) };
    let _ = fs::remove_file(&tmp);
    match placed {
        Ok(()) => Ok(key),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            Err(Error::config(format!("key file {}", path.display()), "exists already (keygen --force replaces it; every rig holding it then needs the new one)"))
        }
        Err(e) => Err(Error::io(ctx("write"), e)),
    }
}

/// The key at `path`, made there first if there is no file (the virtual
/// rig's default: a fresh machine's first `virtual-rig` makes the key that
/// the hosts on it then find). Returns the key and whether it was made.
pub fn find_or_make_key(path: &Path) -> Result<(Key, bool)> {
    if path.exists() {
        return read_key_file(path).map(|k| (k, false));
    }
    match write_new_key(path, false) {
        Ok(k) => Ok((k, true)),
        // Another process made it in between: use theirs.
        Err(Error::Config { .. }) if path.exists() => read_key_file(path).map(|k| (k, false)),
        Err(e) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tag_verifies_only_its_bytes_under_its_key() {
        let k = Key::from_bytes([0x0b; 32]);
        let tag = k.sign(b"Hi There");
        assert!(k.verify(b"Hi There", &tag));
        assert!(!k.verify(b"Hi there", &tag));
        assert!(!Key::from_bytes([0x0c; 32]).verify(b"Hi There", &tag));
    }

    #[test]
    fn hex_round_trip_and_bad_text() {
        let k = Key::from_bytes([7; 32]);
        assert_eq!(Key::from_hex("f", &k.to_hex()).unwrap(), k);
        assert!(Key::from_hex("f", "abc").is_err());
        assert!(Key::from_hex("f", &"zz".repeat(32)).is_err());
    }
}
