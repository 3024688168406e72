//! Reading measured logs: errors name the row; repairs only when asked.

use sysid::{read_csv_from, DataError, Repair};

fn csv(rows: &[&str]) -> String {
    let mut s = String::from("t,u,x,theta\n");
    for r in rows {
        s.push_str(r);
        s.push('\n');
    }
    s
}

fn good_rows() -> Vec<String> {
    (0..20).map(|i| format!("{},{},0.0,0.1", i as f64 * 0.005, 0.5)).collect()
}

fn read(rows: &[String], repair: Repair) -> Result<sysid::Log, DataError> {
    let refs: Vec<&str> = rows.iter().map(|s| s.as_str()).collect();
    read_csv_from(csv(&refs).as_bytes(), repair)
}

#[test]
fn reads_a_clean_log() {
    let log = read(&good_rows(), Repair::default()).unwrap();
    assert_eq!(log.len(), 20);
    assert!((log.period_s() - 0.005).abs() < 1e-12);
    assert!(log.x_dot_m_s.is_none());
}

#[test]
fn optional_velocity_columns_are_read() {
    let text = "t,u,x,theta,x_dot,theta_dot\n".to_string()
        + &(0..12).map(|i| format!("{},0,0,0,{},2\n", i as f64 * 0.005, i)).collect::<String>();
    let log = read_csv_from(text.as_bytes(), Repair::default()).unwrap();
    assert_eq!(log.x_dot_m_s.unwrap()[3], 3.0);
    assert_eq!(log.theta_dot_rad_s.unwrap()[0], 2.0);
}

#[test]
fn missing_column_is_named() {
    let text = "t,u,x\n0,0,0\n";
    assert_eq!(read_csv_from(text.as_bytes(), Repair::default()).unwrap_err(), DataError::MissingColumn("theta"));
}

/// Issue 34: a `t;u;x` header got "missing column t"; it is one column, and the message says so.
#[test]
fn a_header_of_another_separator_is_named_as_such() {
    for (text, sep) in [("t;u;x;theta\n0;0;0;0\n", ';'), ("t\tu\tx\ttheta\n0\t0\t0\t0\n", '\t')] {
        let err = read_csv_from(text.as_bytes(), Repair::default()).unwrap_err();
        assert!(matches!(err, DataError::WrongSeparator { sep: s, .. } if s == sep), "{err}");
        assert!(err.to_string().contains("needs commas"), "{err}");
    }
}

#[test]
fn nan_names_the_row_and_is_repaired_only_when_asked() {
    let mut rows = good_rows();
    rows[5] = "0.025,nan,0.0,0.1".into();
    let err = read(&rows, Repair::default()).unwrap_err();
    assert_eq!(err, DataError::NaN { row: 7, column: "u".into() });
    assert!(err.to_string().starts_with("row 7: u is NaN"));
    let log = read(&rows, Repair { interpolate_nan: true, ..Repair::default() }).unwrap();
    assert_eq!(log.u[5], 0.5);
}

#[test]
fn two_nans_in_a_row_are_not_interpolated() {
    let mut rows = good_rows();
    rows[5] = "0.025,0.5,,0.1".into();
    rows[6] = "0.03,0.5,,0.1".into();
    let err = read(&rows, Repair { interpolate_nan: true, ..Repair::default() }).unwrap_err();
    assert_eq!(err, DataError::NaN { row: 7, column: "x".into() });
}

#[test]
fn duplicate_time_names_the_row_and_can_be_dropped() {
    let mut rows = good_rows();
    rows.insert(4, rows[3].clone());
    assert_eq!(read(&rows, Repair::default()).unwrap_err(), DataError::Duplicate { row: 6, t: 0.015 });
    let log = read(&rows, Repair { drop_duplicates: true, ..Repair::default() }).unwrap();
    assert_eq!(log.len(), 20);
}

#[test]
fn unsorted_time_names_the_row() {
    let mut rows = good_rows();
    rows.swap(8, 9);
    assert!(matches!(read(&rows, Repair::default()).unwrap_err(), DataError::Unsorted { row: 11, .. }));
}

#[test]
fn gap_names_the_row() {
    let mut rows = good_rows();
    rows.remove(10);
    let err = read(&rows, Repair::default()).unwrap_err();
    assert!(matches!(err, DataError::Gap { row: 12, .. }), "{err}");
}

#[test]
fn bad_number_names_row_and_column() {
    let mut rows = good_rows();
    rows[2] = "0.01,abc,0,0".into();
    assert!(matches!(read(&rows, Repair::default()).unwrap_err(), DataError::BadValue { row: 4, ref column, .. } if column == "u"));
}

#[test]
fn repair_list_parses() {
    assert_eq!(Repair::parse("drop-duplicates, interpolate-nan").unwrap(), Repair { drop_duplicates: true, interpolate_nan: true, fill_gaps: false });
    assert!(Repair::parse("guess").is_err());
}

// ---- issue 12/13: bad and implausible input ----

fn read_text(text: &str, repair: Repair) -> Result<sysid::Log, DataError> {
    read_csv_from(text.as_bytes(), repair)
}

#[test]
fn constant_time_with_all_repairs_is_an_error_not_a_panic() {
    let rows: Vec<String> = (0..20).map(|_| "0.5,0.5,0.0,0.1".to_string()).collect();
    let err = read(&rows, Repair::parse("all").unwrap()).unwrap_err();
    assert_eq!(err, DataError::TooShort { rows: 1, dropped: 19 }, "{err}");
    assert!(err.to_string().contains("after dropping 19 duplicate"), "{err}");
}

#[test]
fn the_row_minimum_counts_rows_left_after_dropping_duplicates() {
    // 12 rows, 4 of them repeats: 8 distinct samples are too few.
    let mut rows: Vec<String> = (0..8).map(|i| format!("{},0.5,0.0,0.1", i as f64 * 0.005)).collect();
    for k in [1, 3, 5, 7] {
        rows.insert(k, rows[k - 1].clone());
    }
    assert_eq!(rows.len(), 12);
    let err = read(&rows, Repair { drop_duplicates: true, ..Repair::default() }).unwrap_err();
    assert_eq!(err, DataError::TooShort { rows: 8, dropped: 4 }, "{err}");
}

#[test]
fn infinite_values_are_refused_naming_row_and_column() {
    for (col, cell) in [(1, "inf"), (2, "inf"), (3, "-inf"), (2, "1e400")] {
        let mut rows = good_rows();
        let mut f: Vec<&str> = rows[5].split(',').collect();
        f[col] = cell;
        rows[5] = f.join(",");
        let err = read(&rows, Repair::parse("all").unwrap()).unwrap_err();
        let name = ["t", "u", "x", "theta"][col];
        assert!(matches!(&err, DataError::NonFinite { row: 7, column, .. } if column == name), "{cell} in {name}: {err}");
        assert!(err.to_string().contains(name) && err.to_string().contains("row 7"), "{err}");
    }
}

#[test]
fn infinite_velocity_is_refused() {
    let text = "t,u,x,theta,x_dot,theta_dot\n".to_string()
        + &(0..12).map(|i| format!("{},0,0,0,{},0\n", i as f64 * 0.005, if i == 4 { "inf" } else { "0" })).collect::<String>();
    let err = read_text(&text, Repair::default()).unwrap_err();
    assert!(matches!(&err, DataError::NonFinite { row: 6, column, .. } if column == "x_dot"), "{err}");
}

#[test]
fn implausible_magnitudes_are_refused_with_the_allowed_range() {
    for (col, cell, name) in [(2, "1e300", "x"), (3, "1e10", "theta"), (1, "5e6", "u")] {
        let mut rows = good_rows();
        let mut f: Vec<&str> = rows[3].split(',').collect();
        f[col] = cell;
        rows[3] = f.join(",");
        let err = read(&rows, Repair::default()).unwrap_err();
        assert!(matches!(&err, DataError::OutOfRange { row: 5, column, .. } if column == name), "{name}: {err}");
        assert!(err.to_string().contains("allowed"), "{err}");
    }
}

#[test]
fn an_empty_file_says_it_is_empty() {
    assert_eq!(read_text("", Repair::default()).unwrap_err(), DataError::Empty);
    assert!(read_text("", Repair::default()).unwrap_err().to_string().contains("empty"));
    assert_eq!(read_text("t,u,x,theta\n", Repair::default()).unwrap_err(), DataError::NoRows);
}

#[test]
fn theta_in_degrees_is_refused() {
    // A hanging pendulum logged in degrees: 180 +- noise.
    let rows: Vec<String> = (0..40).map(|i| format!("{},0,0.0,{}", i as f64 * 0.005, if i % 2 == 0 { 179.9 } else { -179.95 })).collect();
    let err = read(&rows, Repair::default()).unwrap_err();
    assert!(matches!(&err, DataError::Degrees { column, .. } if column == "theta"), "{err}");
    assert!(err.to_string().contains("degrees"), "{err}");
}

/// A hanging pendulum at the +-pi seam, swinging slightly, with one NaN on the seam.
fn seam_rows() -> Vec<String> {
    (0..40)
        .map(|i| {
            let a = std::f64::consts::PI + 0.002 * (i as f64 * 0.3).sin();
            let w = env_core::sensors::wrap_angle(a);
            format!("{},0,0.0,{w}", i as f64 * 0.005)
        })
        .collect()
}

#[test]
fn interpolate_nan_on_the_seam_interpolates_the_unwrapped_angle() {
    let mut rows = seam_rows();
    // Find a sample whose neighbours straddle the seam.
    let vals: Vec<f64> = rows.iter().map(|r| r.rsplit(',').next().unwrap().parse().unwrap()).collect();
    let k = (1..39).find(|&i| vals[i - 1].signum() != vals[i + 1].signum()).expect("a seam crossing");
    rows[k] = format!("{},0,0.0,nan", k as f64 * 0.005);
    let log = read(&rows, Repair { interpolate_nan: true, ..Repair::default() }).unwrap();
    assert!(log.theta_rad[k].abs() > 3.1, "filled with {} beside {} and {}", log.theta_rad[k], vals[k - 1], vals[k + 1]);
    assert_eq!(log.repairs.len(), 1, "{:?}", log.repairs);
    assert!(log.repairs[0].contains("theta") && log.repairs[0].contains(&format!("row {}", k + 2)), "{:?}", log.repairs);
}

#[test]
fn every_repair_is_recorded() {
    let mut rows = good_rows();
    rows[5] = "0.025,nan,0.0,0.1".into();
    rows.insert(9, rows[8].clone());
    let log = read(&rows, Repair::parse("all").unwrap()).unwrap();
    assert_eq!(log.repairs.len(), 2, "{:?}", log.repairs);
    assert!(log.repairs.iter().any(|r| r.contains("duplicate") && r.contains("row 11")), "{:?}", log.repairs);
    assert!(log.repairs.iter().any(|r| r.contains("u") && r.contains("row 7")), "{:?}", log.repairs);
    assert!(read(&good_rows(), Repair::parse("all").unwrap()).unwrap().repairs.is_empty());
}

#[test]
fn a_velocity_under_the_theta_header_is_flagged() {
    // theta_dot logged twice: once under "theta"; the theta column's derivative
    // does not follow theta_dot, the column itself does.
    let text = "t,u,x,theta,x_dot,theta_dot\n".to_string()
        + &(0..200)
            .map(|i| {
                let t = i as f64 * 0.005;
                let thd = 0.8 * (4.1 * t).cos();
                format!("{t},0,0,{thd},0,{thd}\n")
            })
            .collect::<String>();
    let log = read_text(&text, Repair::default()).unwrap();
    assert!(log.warnings.iter().any(|w| w.contains("theta") && w.contains("velocity")), "{:?}", log.warnings);
}

#[test]
fn a_consistent_log_gets_no_warning() {
    let text = "t,u,x,theta,x_dot,theta_dot\n".to_string()
        + &(0..200)
            .map(|i| {
                let t = i as f64 * 0.005;
                format!("{t},0,0,{},0,{}\n", 0.2 * (4.1 * t).sin(), 0.82 * (4.1 * t).cos())
            })
            .collect::<String>();
    let log = read_text(&text, Repair::default()).unwrap();
    assert!(log.warnings.is_empty(), "{:?}", log.warnings);
}

/// Input that is not a text log stops the read at once: `/dev/zero` (an
/// endless run of NUL bytes; it took 845 MB and aborted) and a line of
/// 10 000 characters, each an error naming the row; memory stays bounded
/// (the reader holds at most one line of MAX_LINE_BYTES).
#[test]
fn binary_and_endless_lines_are_refused_at_once() {
    let e = sysid::read_csv(std::path::Path::new("/dev/zero"), Repair::default()).unwrap_err();
    assert!(matches!(e, DataError::Unreadable { row: 1, .. }) && e.to_string().contains("binary data"), "{e}");
    let long = format!("t,u,x,theta\n{}\n", "1".repeat(10_000));
    let e = read_csv_from(long.as_bytes(), Repair::default()).unwrap_err();
    assert!(matches!(e, DataError::Unreadable { row: 2, .. }) && e.to_string().contains("longer than 4096 bytes"), "{e}");
}

/// Rows without end (a stream that never stops) are refused after the row
/// limit with the hint to cut the log: the read stops there, it does not
/// run on (this test would not end otherwise).
#[test]
fn a_log_longer_than_the_row_limit_is_refused_after_reading_that_many_rows() {
    struct Endless(u64, Vec<u8>);
    impl std::io::Read for Endless {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.1.is_empty() {
                self.1 = if self.0 == 0 { b"t,u,x,theta\n".to_vec() } else { format!("{},0,0,3.14\n", self.0 as f64 * 0.005).into_bytes() };
                self.0 += 1;
            }
            let n = buf.len().min(self.1.len());
            buf[..n].copy_from_slice(&self.1[..n]);
            self.1.drain(..n);
            Ok(n)
        }
    }
    let e = sysid::read_csv_from_limited(Endless(0, vec![]), Repair::default(), 2000).unwrap_err();
    assert!(matches!(e, DataError::TooLong { max_rows: 2000, .. }), "{e}");
    let text = e.to_string();
    assert!(text.contains("more than 2000 rows") && text.contains("cover 10 s") && text.contains("head -n 2001") && text.contains("--max-rows"), "{text}");
    // At the limit exactly, the log is read.
    let rows: String = (1..=2000).map(|i| format!("{},0,0,3.14\n", i as f64 * 0.005)).collect();
    assert_eq!(sysid::read_csv_from_limited(format!("t,u,x,theta\n{rows}").as_bytes(), Repair::default(), 2000).unwrap().len(), 2000);
}
