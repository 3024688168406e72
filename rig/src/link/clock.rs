//! The time every rig loop runs on, behind one trait: the host loop, the
//! start-up, the session and the virtual rig ask a [`Clock`] what time it
//! is and wait on it, never on `Instant` or `thread::sleep` directly.
//!
//! [`RealClock`] is the monotonic clock with the loops' sleep-then-spin
//! waits. The simulation's `SimClock` (in the virtual rig's layer, above
//! this one) is a virtual clock that advances only when the loop waits: a
//! stalled machine then stalls nothing, a run is replayed exactly from its
//! seed, and a 30 s run takes milliseconds. The loops cannot tell the two
//! apart: the clock comes with the `Link` they are given.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::timing::sleep_until;

/// A clock; times are durations since the clock's own start.
pub trait Clock: Send + Sync {
    /// Time since this clock started.
    fn now(&self) -> Duration;
    /// Waits until `t`, precisely (real: sleep, then spin the last stretch).
    fn sleep_until(&self, t: Duration);
    /// Waits about `d`, coarsely (real: `thread::sleep`, which may overshoot).
    fn sleep(&self, d: Duration);
    /// One turn of a busy wait that polls something until `until` (real:
    /// a spin-loop hint; virtual: time moves on to the next event, never
    /// past `until` unless the machine stalls there).
    fn pause(&self, until: Duration);
    /// Whether time is simulated (the session then waits for its caller's
    /// answer without a real-time timeout).
    fn is_virtual(&self) -> bool {
        false
    }
}

/// The monotonic clock of this machine.
pub struct RealClock {
    start: Instant,
}

impl RealClock {
    /// A real clock starting now.
    pub fn new() -> Arc<dyn Clock> {
        Arc::new(RealClock { start: Instant::now() })
    }
}

impl Clock for RealClock {
    fn now(&self) -> Duration {
        self.start.elapsed()
    }

    fn sleep_until(&self, t: Duration) {
        sleep_until(self.start + t);
    }

    fn sleep(&self, d: Duration) {
        std::thread::sleep(d);
    }

    fn pause(&self, _until: Duration) {
        std::hint::spin_loop();
    }
}

/// `t` moved by `by_s` seconds (either way), not before the clock's start.
pub fn shift(t: Duration, by_s: f64) -> Duration {
    if by_s >= 0.0 {
        t + Duration::from_secs_f64(by_s)
    } else {
        t.saturating_sub(Duration::from_secs_f64(-by_s))
    }
}

/// Seconds between two clock times, signed (`a - b`).
pub fn secs_between(a: Duration, b: Duration) -> f64 {
    a.as_secs_f64() - b.as_secs_f64()
}
