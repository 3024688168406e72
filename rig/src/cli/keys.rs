//! `cartpend-rig keygen`, and the `--key` / `--unsigned` options that
//! `deploy` and `virtual-rig` share: how the link is secured.

use std::path::PathBuf;

use clap::Args;

use crate::error::Result;
use crate::link::key::{default_key_path, write_new_key};
use crate::timing::say_stdout;

#[derive(Args)]
pub(crate) struct KeygenArgs {
    /// Where to write it (default: $CARTPEND_RIG_KEY, else
    /// ~/.config/cartpend/rig.key).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing key file (every rig and host holding the old key
    /// then needs the new one).
    #[arg(long)]
    force: bool,
}

/// How the link is secured: signed with a key file (the default), or unsigned.
#[derive(Args)]
pub(crate) struct KeyArgs {
    /// The session key's file, made by `cartpend-rig keygen` (mode 0600;
    /// default: $CARTPEND_RIG_KEY, else ~/.config/cartpend/rig.key).
    #[arg(long, value_name = "PATH")]
    pub(crate) key: Option<PathBuf>,
    /// No signing: for a rig on a private cable only. The rig takes unsigned
    /// frames only when it was started with --unsigned too.
    #[arg(long, conflicts_with = "key")]
    pub(crate) unsigned: bool,
}

/// Writes a new key file and says where, with its fingerprint.
pub(crate) fn keygen_cmd(a: KeygenArgs) -> Result<bool> {
    let path = a.out.unwrap_or_else(default_key_path);
    let k = write_new_key(&path, a.force)?;
    say_stdout(&format!("key {} (fingerprint {}), mode 0600: give the rig and its hosts this file", path.display(), k.fingerprint()));
    Ok(true)
}
