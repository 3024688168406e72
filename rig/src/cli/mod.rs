//! `cartpend-rig`'s command line: the virtual rig, deploying a policy on a
//! rig, log export and the session key. In the library (not only the binary) so that the
//! Python extension runs the same `main` ([`main_with_args`]) and one wheel
//! carries the tool: the `cartpend-rig` console script. The command line
//! sits above every layer (it composes the real and the virtual rig, as the
//! binary's `main` did), and nothing imports it.

mod deploy;
mod keys;
mod log;
mod stop_signals;
mod virtual_rig;

use clap::{Parser, Subcommand};

use crate::error::Result;
use crate::timing::die_with_parent;
use self::deploy::{deploy_cmd, DeployArgs};
use self::keys::{keygen_cmd, KeygenArgs};
use self::log::{log_cmd, LogCmd};
use self::virtual_rig::{virtual_rig_cmd, VirtualRigArgs};

#[derive(Parser)]
#[command(name = "cartpend-rig", about = "Deploy policies on the cart-pendulum rig (or the virtual rig) at 200 Hz")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Serve the simulator behind the rig protocol, in real time, with fault injection.
    VirtualRig(VirtualRigArgs),
    /// Run a policy on a rig for N seconds, print live status, write the log.
    Deploy(DeployArgs),
    /// Work with run logs.
    Log {
        #[command(subcommand)]
        cmd: LogCmd,
    },
    /// Make the session key (the pre-shared key that signs every frame):
    /// 64 hex digits in a file of mode 0600. Give the rig and its hosts the
    /// same file.
    Keygen(KeygenArgs),
}

/// Runs `cartpend-rig` with `args` (the program name first) and returns
/// its exit status: 0 done, 2 a safety stop ended the run, 1 an error
/// (printed). `--help` and bad arguments end the process, as clap does in a
/// binary. The process dies with its parent (SIGTERM when the parent goes,
/// which the deploy loop and the virtual rig take as Ctrl-C: a safe stop),
/// so call it from a process of its own, on its main thread.
pub fn main_with_args<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let cli = Cli::parse_from(args);
    // Die (safely: SIGTERM is a Ctrl-C) with the parent that started us.
    if let Err(e) = die_with_parent() {
        eprintln!("error: {e}");
        return 1;
    }
    match run(cli.cmd) {
        Ok(true) => 0,
        Ok(false) => 2,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

fn run(cmd: Cmd) -> Result<bool> {
    match cmd {
        Cmd::VirtualRig(a) => virtual_rig_cmd(a).map(|_| true),
        Cmd::Deploy(a) => deploy_cmd(a),
        Cmd::Log { cmd } => log_cmd(cmd),
        Cmd::Keygen(a) => keygen_cmd(a),
    }
}
