//! Reading measured logs: errors name the row; repairs only when asked.

use sysid::data::{read_csv_from, DataError, Repair};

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

fn read(rows: &[String], repair: Repair) -> Result<sysid::data::Log, DataError> {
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
    assert_eq!(Repair::parse("drop-duplicates, interpolate-nan").unwrap(), Repair { drop_duplicates: true, interpolate_nan: true });
    assert!(Repair::parse("guess").is_err());
}
