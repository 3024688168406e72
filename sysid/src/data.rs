//! Measured logs: reading and checking the rig's CSV, and writing it back.
//!
//! A log is one experiment sampled at a fixed rate: time, the amplifier
//! command, and the measured cart position and pendulum angle (velocities
//! optional). Bad rows are errors that name the row (1-based, counting the
//! header as row 1, as a spreadsheet shows it); they are repaired only when
//! the caller asks for that repair.

use std::path::Path;

use thiserror::Error;

/// One measured experiment, one entry per sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Log {
    pub t_s: Vec<f64>,
    /// Amplifier command (A in current mode, V in voltage mode).
    pub u: Vec<f64>,
    pub x_m: Vec<f64>,
    pub theta_rad: Vec<f64>,
    pub x_dot_m_s: Option<Vec<f64>>,
    pub theta_dot_rad_s: Option<Vec<f64>>,
}

impl Log {
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// Sample period, s (the median step, so one repaired gap cannot skew it).
    pub fn period_s(&self) -> f64 {
        let mut d: Vec<f64> = self.t_s.windows(2).map(|w| w[1] - w[0]).collect();
        if d.is_empty() {
            return 0.0;
        }
        d.sort_by(|a, b| a.total_cmp(b));
        d[d.len() / 2]
    }

    /// Duration, s.
    pub fn duration_s(&self) -> f64 {
        match (self.t_s.first(), self.t_s.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }
}

/// Repairs the reader may make, each only when asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Repair {
    /// Drop a row whose time equals the previous row's (keep the first).
    pub drop_duplicates: bool,
    /// Replace an isolated NaN (finite neighbours on both sides) by the mean of its neighbours.
    pub interpolate_nan: bool,
}

impl Repair {
    /// Parses a comma-separated list: `drop-duplicates`, `interpolate-nan`, `all`.
    pub fn parse(list: &str) -> Result<Repair, String> {
        let mut r = Repair::default();
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match item {
                "drop-duplicates" => r.drop_duplicates = true,
                "interpolate-nan" => r.interpolate_nan = true,
                "all" => r = Repair { drop_duplicates: true, interpolate_nan: true },
                _ => return Err(format!("unknown repair {item:?}; allowed: drop-duplicates, interpolate-nan, all")),
            }
        }
        Ok(r)
    }
}

/// Why a log could not be read. Rows are 1-based file lines (header = row 1).
#[derive(Debug, Error, PartialEq)]
pub enum DataError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
    #[error("header: missing required column {0:?} (need t, u, x, theta; optional x_dot, theta_dot)")]
    MissingColumn(&'static str),
    #[error("row {row}: column {column:?}: {message}")]
    BadValue { row: usize, column: String, message: String },
    #[error("row {row}: {column} is NaN (pass --repair interpolate-nan to fill isolated NaNs)")]
    NaN { row: usize, column: String },
    #[error("row {row}: time {t} s repeats the previous row (pass --repair drop-duplicates)")]
    Duplicate { row: usize, t: f64 },
    #[error("row {row}: time {t} s is before the previous row's {prev} s: rows must be in time order")]
    Unsorted { row: usize, t: f64, prev: f64 },
    #[error("row {row}: gap of {gap_s} s after t = {t} s, but the log's period is {period_s} s: rows must be at a fixed rate")]
    Gap { row: usize, t: f64, gap_s: f64, period_s: f64 },
    #[error("the log has {0} rows; need at least 10")]
    TooShort(usize),
}

/// Column indices of the header.
struct Columns {
    t: usize,
    u: usize,
    x: usize,
    theta: usize,
    x_dot: Option<usize>,
    theta_dot: Option<usize>,
}

/// Reads and checks a measured log.
pub fn read_csv(path: &Path, repair: Repair) -> Result<Log, DataError> {
    let file = std::fs::File::open(path)
        .map_err(|e| DataError::Io { path: path.display().to_string(), message: e.to_string() })?;
    read_csv_from(file, repair)
}

/// Reads and checks a measured log from any reader (tests, stdin).
pub fn read_csv_from(reader: impl std::io::Read, repair: Repair) -> Result<Log, DataError> {
    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(reader);
    let header = rdr.headers().map_err(|e| DataError::Io { path: "header".into(), message: e.to_string() })?.clone();
    let find = |name: &str| header.iter().position(|h| h == name);
    let cols = Columns {
        t: find("t").ok_or(DataError::MissingColumn("t"))?,
        u: find("u").ok_or(DataError::MissingColumn("u"))?,
        x: find("x").ok_or(DataError::MissingColumn("x"))?,
        theta: find("theta").ok_or(DataError::MissingColumn("theta"))?,
        x_dot: find("x_dot"),
        theta_dot: find("theta_dot"),
    };
    // Rows as read, with their file row numbers, before any check.
    let mut rows: Vec<(usize, [f64; 6])> = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let row = i + 2;
        let rec = rec.map_err(|e| DataError::BadValue { row, column: "-".into(), message: e.to_string() })?;
        let get = |c: usize, name: &str| -> Result<f64, DataError> {
            let s = rec.get(c).unwrap_or("");
            parse_number(s).map_err(|message| DataError::BadValue { row, column: name.into(), message })
        };
        let opt = |c: Option<usize>, name: &str| -> Result<f64, DataError> { c.map_or(Ok(0.0), |c| get(c, name)) };
        rows.push((
            row,
            [
                get(cols.t, "t")?,
                get(cols.u, "u")?,
                get(cols.x, "x")?,
                get(cols.theta, "theta")?,
                opt(cols.x_dot, "x_dot")?,
                opt(cols.theta_dot, "theta_dot")?,
            ],
        ));
    }
    if rows.len() < 10 {
        return Err(DataError::TooShort(rows.len()));
    }
    check_times(&mut rows, repair)?;
    fill_nans(&mut rows, repair)?;
    let col = |k: usize| rows.iter().map(|r| r.1[k]).collect::<Vec<f64>>();
    Ok(Log {
        t_s: col(0),
        u: col(1),
        x_m: col(2),
        theta_rad: col(3),
        x_dot_m_s: cols.x_dot.map(|_| col(4)),
        theta_dot_rad_s: cols.theta_dot.map(|_| col(5)),
    })
}

/// A number, or NaN for an empty cell or `nan` (checked later, where the row can be named).
fn parse_number(s: &str) -> Result<f64, String> {
    if s.is_empty() || s.eq_ignore_ascii_case("nan") {
        return Ok(f64::NAN);
    }
    s.parse::<f64>().map_err(|_| format!("not a number: {s:?}"))
}

const COLUMN_NAMES: [&str; 6] = ["t", "u", "x", "theta", "x_dot", "theta_dot"];

/// Times must be finite, increasing, without repeats, at a fixed rate.
fn check_times(rows: &mut Vec<(usize, [f64; 6])>, repair: Repair) -> Result<(), DataError> {
    if let Some((row, _)) = rows.iter().find(|r| !r.1[0].is_finite()) {
        return Err(DataError::NaN { row: *row, column: "t".into() });
    }
    let mut kept: Vec<(usize, [f64; 6])> = Vec::with_capacity(rows.len());
    for r in rows.drain(..) {
        if let Some(prev) = kept.last() {
            let (t, tp) = (r.1[0], prev.1[0]);
            if t == tp {
                if repair.drop_duplicates {
                    continue;
                }
                return Err(DataError::Duplicate { row: r.0, t });
            }
            if t < tp {
                return Err(DataError::Unsorted { row: r.0, t, prev: tp });
            }
        }
        kept.push(r);
    }
    *rows = kept;
    let mut steps: Vec<f64> = rows.windows(2).map(|w| w[1].1[0] - w[0].1[0]).collect();
    steps.sort_by(|a, b| a.total_cmp(b));
    let period = steps[steps.len() / 2];
    for w in rows.windows(2) {
        let gap = w[1].1[0] - w[0].1[0];
        // A fixed rate within 10 % jitter: logged timestamps are rounded.
        if (gap - period).abs() > 0.1 * period {
            return Err(DataError::Gap { row: w[1].0, t: w[0].1[0], gap_s: gap, period_s: period });
        }
    }
    Ok(())
}

/// NaNs in the data columns are errors, or, if asked, isolated ones are interpolated.
fn fill_nans(rows: &mut [(usize, [f64; 6])], repair: Repair) -> Result<(), DataError> {
    for k in 1..6 {
        for i in 0..rows.len() {
            if !rows[i].1[k].is_nan() {
                continue;
            }
            let isolated = i > 0 && i + 1 < rows.len() && rows[i - 1].1[k].is_finite() && rows[i + 1].1[k].is_finite();
            if repair.interpolate_nan && isolated {
                rows[i].1[k] = 0.5 * (rows[i - 1].1[k] + rows[i + 1].1[k]);
            } else {
                return Err(DataError::NaN { row: rows[i].0, column: COLUMN_NAMES[k].into() });
            }
        }
    }
    Ok(())
}

/// Writes a log with all six columns (velocities as zeros if absent).
pub fn write_csv(path: &Path, log: &Log) -> Result<(), DataError> {
    let io = |e: csv::Error| DataError::Io { path: path.display().to_string(), message: e.to_string() };
    let mut w = csv::Writer::from_path(path).map_err(io)?;
    w.write_record(COLUMN_NAMES).map_err(io)?;
    let zeros = vec![0.0; log.len()];
    let xd = log.x_dot_m_s.as_ref().unwrap_or(&zeros);
    let thd = log.theta_dot_rad_s.as_ref().unwrap_or(&zeros);
    for i in 0..log.len() {
        let rec = [log.t_s[i], log.u[i], log.x_m[i], log.theta_rad[i], xd[i], thd[i]];
        w.write_record(rec.iter().map(|v| format!("{v}"))).map_err(io)?;
    }
    w.flush().map_err(|e| DataError::Io { path: path.display().to_string(), message: e.to_string() })?;
    Ok(())
}
