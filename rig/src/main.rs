//! `cartpend-rig`: the virtual rig, deploying a policy on a rig, and log
//! export. The command line is the library's (`rig::cli_main`), which the
//! Python extension runs too.

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(rig::cli_main(std::env::args_os()))
}
