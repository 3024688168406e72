//! How well this machine keeps a 200 Hz schedule, no I/O: precise sleep
//! (sleep, then spin the last 400 us), or with `SLEEP_ONLY=1` plain sleep.
//! `RT=1` runs it under SCHED_FIFO.
use std::time::{Duration, Instant};
fn main() {
    let secs: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    if std::env::var("RT").is_ok() {
        if let Err(e) = rig::timing::make_realtime(80) {
            eprintln!("{e}");
        }
    }
    let sleep_only = std::env::var("SLEEP_ONLY").is_ok();
    let t0 = Instant::now() + Duration::from_millis(10);
    let mut s = rig::timing::Samples::default();
    let n = (secs * 200.0) as u32;
    for k in 0..n {
        let d = t0 + Duration::from_micros(5000) * k;
        if sleep_only {
            let now = Instant::now();
            if d > now {
                std::thread::sleep(d - now);
            }
        } else {
            rig::timing::sleep_until(d);
        }
        s.push((Instant::now() - d).as_secs_f64() * 1e6);
    }
    let big = s.us.iter().filter(|&&v| v > 1000.0).count();
    println!("{} ; late > 1 ms: {big}", s.summary());
}
