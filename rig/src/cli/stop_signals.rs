//! The signals that stop `cartpend-rig deploy` safely (the loop zeroes the
//! command in its next cycle and logs the stop), as Ctrl-C does: every
//! signal whose default would end the process with the motor's last command
//! latched on the rig. The `ctrlc` handler takes SIGINT, SIGTERM and SIGHUP;
//! this module the rest (issue 34: SIGQUIT, SIGALRM and SIGUSR1 ended the
//! run with no stop record, the last command 3.09 A), by `signal-hook`,
//! whose handler only sets the stop flag. Left out: SIGKILL and SIGSTOP
//! (no handler can take them), the faults SIGSEGV, SIGBUS, SIGILL, SIGFPE,
//! SIGTRAP and SIGSYS (raised by the process's own fault: going on is no
//! stop), and SIGABRT (`abort()` ends the process whatever a handler does).
//! A signal ignored when the run starts (`nohup`) stays ignored.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use libc::c_int;

use crate::error::{Error, Result};

/// The terminating signals besides SIGINT, SIGTERM and SIGHUP that a
/// handler can catch, the real-time ones included.
pub(crate) fn more_stop_signals() -> Vec<c_int> {
    let mut v = vec![
        libc::SIGQUIT,
        libc::SIGALRM,
        libc::SIGUSR1,
        libc::SIGUSR2,
        libc::SIGVTALRM,
        libc::SIGPROF,
        libc::SIGXCPU,
        libc::SIGXFSZ,
        libc::SIGIO,
        libc::SIGPWR,
        libc::SIGSTKFLT,
    ];
    v.extend(libc::SIGRTMIN()..=libc::SIGRTMAX());
    v
}

/// Sets `stop` on each of [`more_stop_signals`] that is not ignored.
pub(crate) fn stop_on_more_signals(stop: &Arc<AtomicBool>) -> Result<()> {
    for sig in more_stop_signals() {
        if is_ignored(sig) {
            continue;
        }
        signal_hook::flag::register(sig, stop.clone()).map_err(|e| Error::System(format!("cannot handle signal {sig}: {e}")))?;
    }
    Ok(())
}

/// Whether `sig`'s disposition is SIG_IGN (inherited from a `nohup`).
fn is_ignored(sig: c_int) -> bool {
    // SAFETY: a query only (no new action); `old` is written by the call.
    unsafe {
        let mut old: libc::sigaction = std::mem::zeroed();
        libc::sigaction(sig, std::ptr::null(), &mut old) == 0 && old.sa_sigaction == libc::SIG_IGN
    }
}
