//! How well this machine keeps a 200 Hz schedule: precise sleep alone, no I/O.
use std::time::{Duration, Instant};
fn main() {
    let secs: f64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    if std::env::var("RT").is_ok() { if let Err(e) = rig::timing::make_realtime(80) { eprintln!("{e}"); } }
    let t0 = Instant::now() + Duration::from_millis(10);
    let mut s = rig::timing::Samples::default();
    let n = (secs * 200.0) as u32;
    for k in 0..n {
        let d = t0 + Duration::from_micros(5000) * k;
        rig::timing::sleep_until(d);
        s.push((Instant::now() - d).as_secs_f64() * 1e6);
    }
    let big = s.us.iter().filter(|&&v| v > 1000.0).count();
    println!("{} ; late > 1 ms: {big}", s.summary());
}
