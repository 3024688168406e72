//! How well this machine keeps a 200 Hz schedule, no I/O: the loop's own
//! wait (sleep, then spin the last 400 us) on a thread of its own.
//! `RT=1` runs it under SCHED_FIFO. Usage: `timer_probe [SECONDS]`.
use std::time::Duration;
fn main() {
    let secs: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let rt = if std::env::var("RT").is_ok() { 80 } else { 0 };
    let s = rig::timer_probe(secs, Duration::from_micros(5000), rt);
    println!("{} ; late > 100 us: {}, late > 1 ms: {}", s.summary(), s.count_above(100.0), s.count_above(1000.0));
}
