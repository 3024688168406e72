//! Long and endless input (issue 36, item 7): a 10^6-row log (83 min at
//! 200 Hz) must be diagnosed within 60 s or refused early with a hint to
//! cut it, and memory stays bounded on any input. sysid refuses past
//! `MAX_ROWS` (60 000 rows, 5 min): this prints how long the refusal of a
//! 10^6-row file and of `/dev/zero` takes, against reading a 12 000-row
//! (60 s) log in the same run, and the process' peak memory after each.
//!
//! `cargo bench -p sysid --bench long_logs`

use std::io::Write;
use std::time::Instant;

use sysid::{read_csv, DataError, Repair, MAX_ROWS};

/// Peak resident memory of this process so far, MB (Linux; 0 elsewhere).
fn peak_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status.lines().find(|l| l.starts_with("VmHWM:")).and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok()).map_or(0.0, |kb| kb / 1024.0)
}

fn write_log(path: &std::path::Path, rows: usize) {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(w, "t,u,x,theta").unwrap();
    for k in 0..rows {
        let t = k as f64 * 0.005;
        writeln!(w, "{t},{},{},{}", (t * 3.0).sin(), 0.1 * (t * 0.5).sin(), std::f64::consts::PI + 0.01 * (t * 4.0).sin()).unwrap();
    }
}

fn main() {
    let dir = std::env::temp_dir().join(format!("sysid-long-logs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (short, long) = (dir.join("60s.csv"), dir.join("1e6.csv"));
    write_log(&short, 12_000);
    write_log(&long, 1_000_000);
    let t = Instant::now();
    let log = read_csv(&short, Repair::default()).unwrap();
    let peer_s = t.elapsed().as_secs_f64();
    println!("read 12 000 rows (60 s log): {peer_s:.3} s, peak memory {:.0} MB", peak_mb());
    assert_eq!(log.len(), 12_000);
    let t = Instant::now();
    let e = read_csv(&long, Repair::default()).unwrap_err();
    let long_s = t.elapsed().as_secs_f64();
    assert!(matches!(e, DataError::TooLong { max_rows: MAX_ROWS, .. }), "{e}");
    println!("10^6 rows refused after {MAX_ROWS}: {long_s:.3} s ({:.1}x the 12 000-row read), peak memory {:.0} MB", long_s / peer_s, peak_mb());
    let t = Instant::now();
    let e = read_csv(std::path::Path::new("/dev/zero"), Repair::default()).unwrap_err();
    println!("/dev/zero refused: {:.4} s ({e}), peak memory {:.0} MB", t.elapsed().as_secs_f64(), peak_mb());
    std::fs::remove_dir_all(&dir).ok();
}
