//! The log survives a torn last record, skips a damaged one, and exports
//! the CSV header the sim-vs-real workflow reads.

use rig::{flags, Meta, Record, RECORD_LEN};

fn rec(i: u64) -> Record {
    Record {
        cycle: i,
        t_s: i as f64 * 0.005,
        flags: flags::CYCLE | flags::FRESH,
        sensor_seq: i as u32 + 1,
        rig_time_us: i * 5000,
        encoder_counts: i as i32 - 3,
        adc_code: 2000 - i as i32,
        latched_set_point_code: 10 * i as i32,
        obs: [0.001 * i as f64, 0.0, 0.2, -0.1],
        command: 0.5,
        set_point_code: 1365,
        command_seq: i as u32,
        ..Default::default()
    }
}

fn write(path: &std::path::Path, n: u64) {
    let mut m = Meta::new();
    m.insert("amp_units_per_code".into(), (12.0 / 32767.0f64).to_string());
    let mut w = rig::LogWriter::create(path, &m).unwrap();
    for i in 0..n {
        w.append(rec(i));
    }
    assert_eq!(w.finish().unwrap(), n);
}

#[test]
fn every_complete_record_is_recovered_whatever_the_cut() {
    let path = std::env::temp_dir().join(format!("cartpend-log-test-{}.log", std::process::id()));
    write(&path, 50);
    let full = std::fs::read(&path).unwrap();
    let header = full.len() - 50 * RECORD_LEN;
    for cut in [header, header + 1, header + RECORD_LEN - 1, header + RECORD_LEN, header + 17 * RECORD_LEN + 60, full.len()] {
        let l = rig::parse_log(&full[..cut]).unwrap();
        let n = (cut - header) / RECORD_LEN;
        assert_eq!(l.records.len(), n, "cut at {cut}");
        assert_eq!(l.torn_bytes, (cut - header) % RECORD_LEN);
        for (i, r) in l.records.iter().enumerate() {
            assert_eq!(*r, rec(i as u64));
        }
    }
    // A damaged record is skipped, the rest survive.
    let mut bad = full.clone();
    bad[header + 5 * RECORD_LEN + 30] ^= 0xFF;
    let l = rig::parse_log(&bad).unwrap();
    assert_eq!((l.records.len(), l.corrupt), (49, 1));
    // Not a log at all: a clear error.
    assert!(rig::parse_log(b"hello").unwrap_err().to_string().contains("not a cartpend rig log"));
    std::fs::remove_file(&path).ok();
}

#[test]
fn csv_has_the_sim_vs_real_columns_and_the_latched_command() {
    let path = std::env::temp_dir().join(format!("cartpend-log-csv-{}.log", std::process::id()));
    write(&path, 5);
    let l = rig::read_log(&path).unwrap();
    let csv = rig::log_to_csv(&l).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("t,u,x,theta,x_dot,theta_dot,"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 5);
    // Row k's u is the set-point the rig latched at the next sample.
    let scale = 12.0 / 32767.0;
    assert_eq!(rows[1][1].parse::<f64>().unwrap(), 20.0 * scale);
    assert_eq!(rows[2][0].parse::<f64>().unwrap(), 0.01);
    std::fs::remove_file(&path).ok();
}
