//! `cartpend-sysid`: the workflow's command line (`sysid::cli`, which the Python wheel runs too).

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(sysid::cli::main_with_args(std::env::args_os()))
}
