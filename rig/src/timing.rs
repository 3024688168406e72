//! Precise waiting and timing statistics for the 200 Hz loops.
//!
//! `thread::sleep` on Linux wakes 50-100 us late; sleeping until shortly
//! before the deadline and spinning the rest gives wake-ups within a few
//! microseconds, at the price of one core busy for the last stretch.

use std::time::{Duration, Instant};

use crate::error::{Error, Result};

/// How long before a deadline the sleep ends and the spin begins.
pub const SPIN_MARGIN: Duration = Duration::from_micros(400);

/// Waits until `deadline`: sleeps, then spins the last [`SPIN_MARGIN`].
pub fn sleep_until(deadline: Instant) {
    let now = Instant::now();
    if deadline <= now {
        return;
    }
    let left = deadline - now;
    if left > SPIN_MARGIN {
        std::thread::sleep(left - SPIN_MARGIN);
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// Collected samples of one timing quantity, in microseconds.
#[derive(Debug, Clone, Default)]
pub struct Samples {
    pub us: Vec<f64>,
}

/// p50, p99 and max of a set of samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    pub n: usize,
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl Samples {
    pub fn push(&mut self, us: f64) {
        self.us.push(us);
    }

    pub fn summary(&self) -> Summary {
        if self.us.is_empty() {
            return Summary::default();
        }
        let mut v = self.us.clone();
        v.sort_by(|a, b| a.total_cmp(b));
        let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
        Summary { n: v.len(), p50: q(0.5), p99: q(0.99), max: v[v.len() - 1] }
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "p50 {:.1} us, p99 {:.1} us, max {:.1} us (n = {})", self.p50, self.p99, self.max, self.n)
    }
}

/// Puts the calling thread under the real-time FIFO scheduler at
/// `priority` (1-99), so that a busy machine does not delay its wake-ups by
/// whole time slices. Needs root or CAP_SYS_NICE; returns why not otherwise
/// (the loop then runs under the normal scheduler, with worse timing).
pub fn make_realtime(priority: i32) -> Result<()> {
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: plain system call on the calling thread with a valid parameter.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(Error::System(format!("real-time scheduling (SCHED_FIFO {priority}) refused: {}", std::io::Error::from_raw_os_error(r))))
    }
}

/// The machine's own timing, the peer the loop's figures are read against:
/// a bare loop keeping a `period` schedule for `seconds` with the loop's
/// waits (sleep, then spin) and no I/O, on a thread of its own (under
/// SCHED_FIFO at `realtime_priority` when allowed, 0: normal). Returns the
/// wake-up minus scheduled time of every cycle, us.
pub fn timer_probe(seconds: f64, period: Duration, realtime_priority: i32) -> Samples {
    let n = (seconds / period.as_secs_f64()).round() as u32;
    std::thread::spawn(move || {
        if realtime_priority > 0 {
            let _ = make_realtime(realtime_priority);
        }
        let t0 = Instant::now() + Duration::from_millis(10);
        let mut s = Samples::default();
        for k in 0..n {
            let due = t0 + period * k;
            sleep_until(due);
            s.push((Instant::now() - due).as_secs_f64() * 1e6);
        }
        s
    })
    .join()
    .unwrap_or_default()
}

impl Samples {
    /// How many samples exceed `limit_us`.
    pub fn count_above(&self, limit_us: f64) -> usize {
        self.us.iter().filter(|&&v| v > limit_us).count()
    }
}

/// Asks the kernel to send this process SIGTERM when its parent dies
/// (`PR_SET_PDEATHSIG`), so that a `cartpend-rig` started by `cartpend
/// deploy` or `cartpend virtual-rig` stops safely (SIGTERM is handled as
/// Ctrl-C) instead of driving the rig on, re-parented to init, when its
/// parent is killed. If the parent is already gone, returns an error (the
/// caller exits).
pub fn die_with_parent() -> Result<()> {
    // SAFETY: plain system calls without pointers.
    let parent = unsafe { libc::getppid() };
    let r = unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong, 0, 0, 0) };
    if r != 0 {
        return Err(Error::System(format!("PR_SET_PDEATHSIG: {}", std::io::Error::last_os_error())));
    }
    // The parent may have died before the call: then no signal comes.
    if unsafe { libc::getppid() } != parent {
        return Err(Error::System("the parent process is gone".into()));
    }
    Ok(())
}

/// Writes a line to stdout, ignoring errors: a closed stdout (`| head -2`)
/// must never take a loop down.
pub fn say_stdout(line: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
}
