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

/// A log of `seqs` as fresh cycles 0.. at the rig times `times_us`, its records
/// `rec(i)` otherwise (latched code 10 i).
fn log_with(seqs: &[u32], times_us: &[u64]) -> rig::LogContents {
    let mut m = Meta::new();
    m.insert("amp_units_per_code".into(), (12.0 / 32767.0f64).to_string());
    let records = seqs.iter().zip(times_us).enumerate().map(|(i, (&s, &t))| Record { sensor_seq: s, rig_time_us: t, ..rec(i as u64) }).collect::<Vec<_>>();
    rig::parse_log(&rig::encode_log(&m, &records)).unwrap()
}

fn csv_rows(l: &rig::LogContents) -> Vec<Vec<String>> {
    rig::log_to_csv(l).unwrap().lines().skip(1).map(|r| r.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn csv_keeps_the_rigs_order_across_a_wrap_of_its_sequence_number() {
    // Issue 34: sorted by the raw number, the samples after the wrap came first;
    // 0 is never sent, so u32::MAX is followed by 1.
    let m = u32::MAX;
    let l = log_with(&[m - 2, m - 1, m, 1, 2, 3], &[5_000, 10_000, 15_000, 20_000, 25_000, 30_000]);
    let rows = csv_rows(&l);
    let seqs: Vec<u32> = rows.iter().map(|r| r[7].parse().unwrap()).collect();
    assert_eq!(seqs, [m - 2, m - 1, m, 1, 2, 3]);
    let t_ms: Vec<f64> = rows.iter().map(|r| (r[0].parse::<f64>().unwrap() * 1e3 * 1e6).round() / 1e6).collect();
    assert_eq!(t_ms, [0.0, 5.0, 10.0, 15.0, 20.0, 25.0]);
    // The sample before the wrap has its next one: u is the set-point latched there, read back.
    let scale = 12.0 / 32767.0;
    assert_eq!((rows[2][1].parse::<f64>().unwrap(), rows[2][20].as_str()), (30.0 * scale, "1"));
    // A late frame logged after a newer one (across the wrap) takes its place.
    let l = log_with(&[m - 1, 1, m, 2], &[5_000, 15_000, 10_000, 20_000]);
    let seqs: Vec<u32> = csv_rows(&l).iter().map(|r| r[7].parse().unwrap()).collect();
    assert_eq!(seqs, [m - 1, m, 1, 2]);
}

#[test]
fn csv_of_a_rig_clock_that_goes_back_is_an_error_naming_the_sample() {
    // Issue 34: t = 18446744073709.5 s, an unsigned underflow, and no error.
    let l = log_with(&[7, 8, 9, 10], &[1_000_000, 1_005_000, 400_000, 405_000]);
    let e = rig::log_to_csv(&l).unwrap_err().to_string();
    assert!(e.contains("the rig's clock goes back") && e.contains("seq 9") && e.contains("400000 us"), "{e}");
}

#[test]
fn a_flipped_bit_in_the_metadata_leaves_the_records_readable() {
    let path = std::env::temp_dir().join(format!("cartpend-log-meta-{}.log", std::process::id()));
    write(&path, 50);
    let mut bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    bytes[16 + 3] ^= 0x04; // inside the metadata text
    let l = rig::parse_log(&bytes).unwrap();
    assert!(l.meta_damaged);
    assert_eq!((l.records.len(), l.corrupt, l.torn_bytes), (50, 0, 0));
    for (i, r) in l.records.iter().enumerate() {
        assert_eq!(*r, rec(i as u64));
    }
    // No value of it is trusted: the export says why instead of using a damaged scale.
    let e = rig::log_to_csv(&l).unwrap_err().to_string();
    assert!(e.contains("metadata fails its CRC") && e.contains("amp_units_per_code") && e.contains("50 records are intact"), "{e}");
    // A damaged metadata length too.
    bytes[16 + 3] ^= 0x04;
    bytes[13] ^= 0x01;
    let l = rig::parse_log(&bytes).unwrap();
    assert!(l.meta_damaged && l.records.len() == 50, "{} records", l.records.len());
}

#[test]
fn lost_bytes_cost_the_record_they_hit_and_the_reader_resyncs() {
    // Issue 34: seven lost bytes made every record after them "corrupt" (498 of 500).
    let path = std::env::temp_dir().join(format!("cartpend-log-resync-{}.log", std::process::id()));
    write(&path, 500);
    let full = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let header = full.len() - 500 * RECORD_LEN;
    let at = header + 2 * RECORD_LEN + 50;
    let cut = [&full[..at], &full[at + 7..]].concat();
    let l = rig::parse_log(&cut).unwrap();
    assert_eq!((l.records.len(), l.corrupt, l.torn_bytes), (499, 1, 0));
    let cycles: Vec<u64> = l.records.iter().map(|r| r.cycle).collect();
    assert_eq!(cycles, (0..500).filter(|&i| i != 2).collect::<Vec<u64>>());
    // Garbage between records, and a damaged record before a torn end.
    let mut g = [&full[..header + 10 * RECORD_LEN], &[0x5Au8; 333][..], &full[header + 10 * RECORD_LEN..full.len() - 60]].concat();
    let last_whole = g.len() - (RECORD_LEN - 60) - RECORD_LEN;
    g[last_whole + 9] ^= 0x80;
    let l = rig::parse_log(&g).unwrap();
    assert_eq!((l.records.len(), l.corrupt, l.torn_bytes), (498, 3 + 1, RECORD_LEN - 60));
}
