//! Measured logs: reading and checking the rig's CSV, and writing it back.
//!
//! A log is one experiment sampled at a fixed rate: time, the amplifier
//! command, and the measured cart position and pendulum angle (velocities
//! optional). Bad rows are errors that name the row (1-based, counting the
//! header as row 1, as a spreadsheet shows it); they are repaired only when
//! the caller asks for that repair.

use std::path::Path;

use thiserror::Error;

use crate::experiment::noise_sigma;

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
    /// Every repair the reader made, one line each naming the row and column,
    /// so the report can say what was changed in the measured data.
    pub repairs: Vec<String>,
    /// Plausibility doubts that did not stop the read (a column that looks
    /// like another), one line each naming the column.
    pub warnings: Vec<String>,
    /// Rows the `fill-gaps` repair inserted for lost samples (empty: none).
    /// The replay steps the model through them with the command held, and
    /// compares nothing there: they are not measurements.
    pub filled: Vec<bool>,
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
    /// Whether row `i` was inserted for a lost sample.
    pub fn is_filled(&self, i: usize) -> bool {
        self.filled.get(i).copied().unwrap_or(false)
    }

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
    /// Fill a gap of whole periods (lost samples, up to [`MAX_FILLED_PERIODS`])
    /// with rows that hold the command and are not compared ([`Log::filled`]).
    pub fill_gaps: bool,
}

/// Longest gap `fill-gaps` fills, in periods: over a longer one the
/// replay would run open loop on a command nobody measured.
pub const MAX_FILLED_PERIODS: usize = 20;

impl Repair {
    /// Parses a comma-separated list: `drop-duplicates`, `interpolate-nan`, `fill-gaps`, `all`.
    pub fn parse(list: &str) -> Result<Repair, DataError> {
        let mut r = Repair::default();
        for item in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            match item {
                "drop-duplicates" => r.drop_duplicates = true,
                "interpolate-nan" => r.interpolate_nan = true,
                "fill-gaps" => r.fill_gaps = true,
                "all" => r = Repair { drop_duplicates: true, interpolate_nan: true, fill_gaps: true },
                _ => return Err(DataError::UnknownRepair { item: item.to_string() }),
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
    #[error("--repair: unknown repair {item:?}; allowed: drop-duplicates, interpolate-nan, fill-gaps, all")]
    UnknownRepair { item: String },
    #[error("header: missing required column {0:?} (need t, u, x, theta; optional x_dot, theta_dot)")]
    MissingColumn(&'static str),
    #[error("header: {header:?} is one column: the file looks separated by {sep:?}; the reader needs commas (t,u,x,theta)")]
    WrongSeparator { header: String, sep: char },
    #[error("row {row}: column {column:?}: {message}")]
    BadValue { row: usize, column: String, message: String },
    #[error("row {row}: {column} is NaN (pass --repair interpolate-nan to fill isolated NaNs)")]
    NaN { row: usize, column: String },
    #[error("row {row}: time {t} s repeats the previous row (pass --repair drop-duplicates)")]
    Duplicate { row: usize, t: f64 },
    #[error("row {row}: time {t} s is before the previous row's {prev} s: rows must be in time order")]
    Unsorted { row: usize, t: f64, prev: f64 },
    #[error("row {row}: gap of {gap_s} s after t = {t} s, but the log's period is {period_s} s: rows must be at a fixed rate (pass --repair fill-gaps to fill lost samples, whole periods up to {MAX_FILLED_PERIODS})")]
    Gap { row: usize, t: f64, gap_s: f64, period_s: f64 },
    /// `dropped`: duplicate rows dropped before counting.
    #[error("the log has {rows} rows{}; need at least {MIN_ROWS}", dropped_note(*dropped))]
    TooShort { rows: usize, dropped: usize },
    /// The input is not a text log (binary data, an endless line): the read stopped at `row`.
    #[error("row {row}: {message}")]
    Unreadable { row: usize, message: String },
    /// More rows than the limit: the read stopped there.
    #[error("the log has more than {max_rows} rows (the first {max_rows} cover {covers_s:.0} s): a diagnosis' time and memory grow with the rows, so sysid reads at most {max_rows}; cut the log to the stretch that holds the experiment (e.g. `head -n {} FILE > part.csv` keeps the first {max_rows} rows), or raise the limit with --max-rows", max_rows + 1)]
    TooLong { max_rows: usize, covers_s: f64 },
    #[error("the file is empty: expected a header t,u,x,theta[,x_dot,theta_dot] and at least {MIN_ROWS} rows")]
    Empty,
    #[error("the file has a header but no data rows; need at least {MIN_ROWS}")]
    NoRows,
    #[error("row {row}: column {column:?}: {value} is not a finite number")]
    NonFinite { row: usize, column: String, value: f64 },
    #[error("row {row}: column {column:?}: {value} {unit} is implausible; allowed {low}..{high} {unit} ({why})")]
    OutOfRange { row: usize, column: String, value: f64, low: f64, high: f64, unit: &'static str, why: &'static str },
    #[error("column {column:?} reaches {max_abs:.2} (row {row}): it looks like degrees; the reader needs radians in -pi..pi, as the potentiometer reads (multiply by pi/180)")]
    Degrees { row: usize, column: String, max_abs: f64 },
    #[error("the log's sample period is {log_s} s but the profile's rig.control_period_s is {profile_s} s: the replay steps the model once per row; resample the log or use a profile of the log's rate")]
    RateMismatch { log_s: f64, profile_s: f64 },
}

/// Fewest rows a log may have (after repairs): the state fit alone needs 13.
pub const MIN_ROWS: usize = 10;

fn dropped_note(dropped: usize) -> String {
    if dropped > 0 {
        format!(" after dropping {dropped} duplicate time(s)")
    } else {
        String::new()
    }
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

/// Reads and checks a measured log of at most [`MAX_ROWS`] rows.
pub fn read_csv(path: &Path, repair: Repair) -> Result<Log, DataError> {
    read_csv_limited(path, repair, MAX_ROWS)
}

/// [`read_csv`] with a row limit of its own (`--max-rows`).
pub fn read_csv_limited(path: &Path, repair: Repair, max_rows: usize) -> Result<Log, DataError> {
    let file = std::fs::File::open(path)
        .map_err(|e| DataError::Io { path: path.display().to_string(), message: e.to_string() })?;
    read_csv_from_limited(file, repair, max_rows)
}

/// Reads and checks a measured log from any reader (tests, stdin), at
/// most [`MAX_ROWS`] rows.
pub fn read_csv_from(reader: impl std::io::Read, repair: Repair) -> Result<Log, DataError> {
    read_csv_from_limited(reader, repair, MAX_ROWS)
}

/// Longest line the reader takes, bytes: a row of six numbers is under
/// 200. Why a limit: input without line ends (`/dev/zero`, a binary file)
/// would otherwise be buffered as one endless record.
pub const MAX_LINE_BYTES: usize = 4096;

/// Most rows a log may have by default (5 min at 200 Hz). Why: the
/// diagnosis' time grows with the rows (a 60 s, 12 000-row closed-loop log
/// takes ~9 s on 2 cores, `cargo bench -p sysid`), and the rows are held in
/// memory: past this limit the read stops at once and says how to cut the
/// log, so neither time nor memory grows with the input.
pub const MAX_ROWS: usize = 60_000;

/// [`read_csv_from`] with a row limit of its own.
pub fn read_csv_from_limited(reader: impl std::io::Read, repair: Repair, max_rows: usize) -> Result<Log, DataError> {
    let mut rdr = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(TextLines::new(reader));
    let header = rdr.headers().map_err(|e| read_error(e, 1))?.clone();
    if header.iter().all(str::is_empty) {
        return Err(DataError::Empty);
    }
    if let [only] = header.iter().collect::<Vec<_>>()[..] {
        // `t;u;x;theta` read as one column named so: "missing column t" would send the user looking for it
        if let Some(sep) = [';', '\t', ' ', '|'].into_iter().find(|c| only.contains(*c)) {
            return Err(DataError::WrongSeparator { header: only.to_string(), sep });
        }
    }
    let find = |name: &str| header.iter().position(|h| h == name);
    let cols = Columns {
        t: find("t").ok_or(DataError::MissingColumn("t"))?,
        u: find("u").ok_or(DataError::MissingColumn("u"))?,
        x: find("x").ok_or(DataError::MissingColumn("x"))?,
        theta: find("theta").ok_or(DataError::MissingColumn("theta"))?,
        x_dot: find("x_dot"),
        theta_dot: find("theta_dot"),
    };
    let mut rows = read_rows(&mut rdr, &cols, max_rows)?;
    if rows.is_empty() {
        return Err(DataError::NoRows);
    }
    check_ranges(&rows, &cols)?;
    let mut repairs = Vec::new();
    check_times(&mut rows, repair, &mut repairs)?;
    fill_nans(&mut rows, repair, &mut repairs)?;
    let filled = check_rate(&mut rows, repair, &mut repairs)?;
    let col = |k: usize| rows.iter().map(|r| r.1[k]).collect::<Vec<f64>>();
    let mut log = Log {
        t_s: col(0),
        u: col(1),
        x_m: col(2),
        theta_rad: col(3),
        x_dot_m_s: cols.x_dot.map(|_| col(4)),
        theta_dot_rad_s: cols.theta_dot.map(|_| col(5)),
        repairs,
        warnings: vec![],
        filled,
    };
    log.warnings = plausibility_warnings(&log);
    Ok(log)
}

type Row = (usize, [f64; 6]);

/// Rows as read, with their file row numbers; an infinite value (or one
/// too large for f64) is an error here, a NaN is checked later.
fn read_rows<R: std::io::Read>(rdr: &mut csv::Reader<R>, cols: &Columns, max_rows: usize) -> Result<Vec<Row>, DataError> {
    let mut rows: Vec<Row> = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let row = i + 2;
        if i == max_rows {
            let covers_s = rows.last().zip(rows.first()).map_or(0.0, |(b, a)| b.1[0] - a.1[0]);
            return Err(DataError::TooLong { max_rows, covers_s });
        }
        let rec = rec.map_err(|e| read_error(e, row))?;
        let get = |c: usize, name: &str| -> Result<f64, DataError> {
            let v = parse_number(rec.get(c).unwrap_or("")).map_err(|message| DataError::BadValue { row, column: name.into(), message })?;
            if v.is_infinite() {
                return Err(DataError::NonFinite { row, column: name.into(), value: v });
            }
            Ok(v)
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
    Ok(rows)
}

/// A read error of the csv reader as a [`DataError`]: a line
/// [`TextLines`] refused (binary data, a line too long) by its own
/// message, anything else naming the row.
fn read_error(e: csv::Error, row: usize) -> DataError {
    match e.kind() {
        csv::ErrorKind::Io(io) => match io.get_ref().and_then(|e| e.downcast_ref::<BadLine>()) {
            Some(bad) => DataError::Unreadable { row: bad.line, message: bad.message.clone() },
            None => DataError::Unreadable { row, message: io.to_string() },
        },
        _ => DataError::BadValue { row, column: "-".into(), message: e.to_string() },
    }
}

/// A reader that passes text lines only: a NUL byte (binary data) or a
/// line longer than [`MAX_LINE_BYTES`] is an error at once, so that no
/// input is buffered without bound.
struct TextLines<R> {
    inner: R,
    line_bytes: usize,
    /// The line being read, from 1: the csv reader reads ahead (8 KB), so
    /// the row it is at when the error reaches it is not the bad one.
    line: usize,
}

impl<R> TextLines<R> {
    fn new(inner: R) -> Self {
        TextLines { inner, line_bytes: 0, line: 1 }
    }
}

/// A line [`TextLines`] refused, with its number.
#[derive(Debug)]
struct BadLine {
    line: usize,
    message: String,
}

impl std::fmt::Display for BadLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for BadLine {}

impl<R: std::io::Read> std::io::Read for TextLines<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            let line = self.line;
            let bad = |message: String| std::io::Error::new(std::io::ErrorKind::InvalidData, BadLine { line, message });
            match b {
                b'\n' => (self.line_bytes, self.line) = (0, self.line + 1),
                0 => return Err(bad("a NUL byte: this is binary data, not a CSV text log".into())),
                _ => {
                    self.line_bytes += 1;
                    if self.line_bytes > MAX_LINE_BYTES {
                        return Err(bad(format!("a line longer than {MAX_LINE_BYTES} bytes: not a log of numbers (t,u,x,theta per row)")));
                    }
                }
            }
        }
        Ok(n)
    }
}

/// A number, or NaN for an empty cell or `nan` (checked later, where the row can be named).
fn parse_number(s: &str) -> Result<f64, String> {
    if s.is_empty() || s.eq_ignore_ascii_case("nan") {
        return Ok(f64::NAN);
    }
    s.parse::<f64>().map_err(|_| format!("not a number: {s:?}"))
}

const COLUMN_NAMES: [&str; 6] = ["t", "u", "x", "theta", "x_dot", "theta_dot"];

/// Largest angle magnitude the reader accepts, rad: the potentiometer's
/// ADC reads -pi..pi (its +-10 V range is 0.314 rad/V), plus room for an
/// angle offset.
pub const MAX_ABS_THETA_RAD: f64 = std::f64::consts::PI + 0.05;

/// The plausible range of each data column: (bound, unit, why). Values
/// beyond it are a unit or scaling error, not a measurement of this rig.
const PLAUSIBLE: [(f64, &str, &str); 5] = [
    (1000.0, "A or V", "the amplifier's limits are 12 A / 36 V"),
    (10.0, "m", "the rail's half-length is 0.77 m"),
    (MAX_ABS_THETA_RAD, "rad", "the potentiometer reads -pi..pi"),
    (100.0, "m/s", "no cart on a 1.67 m rail moves faster"),
    (1000.0, "rad/s", "no pendulum swings faster"),
];

/// Every data value within its plausible range; a theta column that fits
/// it only in degrees is named as such.
fn check_ranges(rows: &[Row], cols: &Columns) -> Result<(), DataError> {
    let present = [true, true, true, cols.x_dot.is_some(), cols.theta_dot.is_some()];
    for (j, &(bound, unit, why)) in PLAUSIBLE.iter().enumerate().filter(|(j, _)| present[*j]) {
        let k = j + 1;
        let Some((row, v)) = rows.iter().map(|r| (r.0, r.1[k])).find(|(_, v)| v.abs() > bound) else { continue };
        if k == 3 {
            if let Some(e) = degrees(rows) {
                return Err(e);
            }
        }
        return Err(DataError::OutOfRange { row, column: COLUMN_NAMES[k].into(), value: v, low: -bound, high: bound, unit, why });
    }
    Ok(())
}

/// The theta column read as degrees: every value within +-180 (plus the
/// offset room) and at least 5 % of them beyond the radian range.
fn degrees(rows: &[Row]) -> Option<DataError> {
    let th = || rows.iter().map(|r| (r.0, r.1[3])).filter(|(_, v)| !v.is_nan());
    let (row, max_abs) = th().fold((0, 0.0f64), |m, (r, v)| if v.abs() > m.1 { (r, v.abs()) } else { m });
    let beyond = th().filter(|(_, v)| v.abs() > MAX_ABS_THETA_RAD).count();
    let fits = max_abs.to_radians() <= MAX_ABS_THETA_RAD;
    (fits && beyond * 20 >= th().count()).then(|| DataError::Degrees { row, column: "theta".into(), max_abs })
}

/// Times must be finite, increasing, without repeats, at a fixed rate; at
/// least [`MIN_ROWS`] remain after dropping repeats.
fn check_times(rows: &mut Vec<Row>, repair: Repair, repairs: &mut Vec<String>) -> Result<(), DataError> {
    if let Some((row, _)) = rows.iter().find(|r| !r.1[0].is_finite()) {
        return Err(DataError::NaN { row: *row, column: "t".into() });
    }
    let mut kept: Vec<Row> = Vec::with_capacity(rows.len());
    for r in rows.drain(..) {
        if let Some(prev) = kept.last() {
            let (t, tp) = (r.1[0], prev.1[0]);
            if t == tp {
                if repair.drop_duplicates {
                    repairs.push(format!("row {}: duplicate time {t} s dropped (kept row {})", r.0, prev.0));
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
    if rows.len() < MIN_ROWS {
        return Err(DataError::TooShort { rows: rows.len(), dropped: repairs.len() });
    }
    Ok(())
}

/// Every step within 10 % of the median step (logged timestamps are
/// rounded); with `fill_gaps`, a gap of whole periods is filled
/// ([`fill_gap`]). Returns which rows were filled (empty: none).
fn check_rate(rows: &mut Vec<Row>, repair: Repair, repairs: &mut Vec<String>) -> Result<Vec<bool>, DataError> {
    let mut steps: Vec<f64> = rows.windows(2).map(|w| w[1].1[0] - w[0].1[0]).collect();
    steps.sort_by(|a, b| a.total_cmp(b));
    let period = steps[steps.len() / 2];
    let mut out: Vec<Row> = Vec::with_capacity(rows.len());
    let mut filled = Vec::with_capacity(rows.len());
    for r in rows.drain(..) {
        if let Some(prev) = out.last().copied() {
            let gap = r.1[0] - prev.1[0];
            if (gap - period).abs() > 0.1 * period {
                let periods = (gap / period).round();
                let whole = periods >= 2.0 && (gap - periods * period).abs() <= 0.1 * period;
                if !(repair.fill_gaps && whole && periods as usize <= MAX_FILLED_PERIODS) {
                    return Err(DataError::Gap { row: r.0, t: prev.1[0], gap_s: gap, period_s: period });
                }
                let n = periods as usize - 1;
                for row in fill_gap(&prev, &r, n) {
                    out.push(row);
                    filled.push(true);
                }
                repairs.push(format!(
                    "row {}: {n} lost sample(s) after t = {} s filled (command held, x and theta interpolated, not compared in the replay)",
                    r.0, prev.1[0]
                ));
            }
        }
        out.push(r);
        filled.push(false);
    }
    *rows = out;
    Ok(if filled.iter().any(|f| *f) { filled } else { Vec::new() })
}

/// `n` rows evenly between `a` and `b`: the command held at `a`'s (the rig
/// keeps its latched command until a new one comes), the readings
/// interpolated (the angle on its unwrapped value, across the +-pi seam).
/// They carry `b`'s file row number, for messages.
fn fill_gap(a: &Row, b: &Row, n: usize) -> Vec<Row> {
    (1..=n)
        .map(|j| {
            let f = j as f64 / (n + 1) as f64;
            let mut v = [0.0; 6];
            for k in 0..6 {
                v[k] = a.1[k] + f * (b.1[k] - a.1[k]);
            }
            v[1] = a.1[1];
            v[3] = wrap_angle(a.1[3] + f * wrap_angle(b.1[3] - a.1[3]));
            (b.0, v)
        })
        .collect()
}

/// NaNs in the data columns are errors, or, if asked, isolated ones are
/// interpolated: the angle on its unwrapped value, so that a gap beside
/// the +-pi seam (a hanging pendulum reads +-3.14) is filled near +-pi, not 0.
fn fill_nans(rows: &mut [Row], repair: Repair, repairs: &mut Vec<String>) -> Result<(), DataError> {
    for k in 1..6 {
        for i in 0..rows.len() {
            if !rows[i].1[k].is_nan() {
                continue;
            }
            let isolated = i > 0 && i + 1 < rows.len() && rows[i - 1].1[k].is_finite() && rows[i + 1].1[k].is_finite();
            if !(repair.interpolate_nan && isolated) {
                return Err(DataError::NaN { row: rows[i].0, column: COLUMN_NAMES[k].into() });
            }
            let (a, b) = (rows[i - 1].1[k], rows[i + 1].1[k]);
            let v = if k == 3 { wrap_angle(a + 0.5 * wrap_angle(b - a)) } else { 0.5 * (a + b) };
            rows[i].1[k] = v;
            repairs.push(format!("row {}: {} NaN filled with {v} (mean of rows {} and {}{})", rows[i].0, COLUMN_NAMES[k], rows[i - 1].0, rows[i + 1].0, if k == 3 { ", on the unwrapped angle" } else { "" }));
        }
    }
    Ok(())
}

/// The angle in (-pi, pi].
fn wrap_angle(a: f64) -> f64 {
    env_core::sensors::wrap_angle(a)
}

/// Angle noise (from second differences) above which the theta column is
/// unlikely to be a potentiometer angle, rad: 40x the rig's 0.5 mrad.
pub const MAX_THETA_NOISE_RAD: f64 = 0.02;

/// Doubts about columns that read but look like something else: a
/// position column that follows its velocity column instead of
/// integrating to it, an angle as noisy as a derivative.
fn plausibility_warnings(log: &Log) -> Vec<String> {
    let mut w = Vec::new();
    let ts = log.period_s();
    for (name, pos, vel, vname, angle) in [
        ("theta", &log.theta_rad, &log.theta_dot_rad_s, "theta_dot", true),
        ("x", &log.x_m, &log.x_dot_m_s, "x_dot", false),
    ] {
        let Some(vel) = vel else { continue };
        let d: Vec<f64> = pos.windows(2).map(|p| if angle { wrap_angle(p[1] - p[0]) } else { p[1] - p[0] } / ts).collect();
        let (r_deriv, r_self) = (correlation(&d, &vel[1..]), correlation(&pos[1..], &vel[1..]));
        if let (Some(rd), Some(rs)) = (r_deriv, r_self) {
            if rs > 0.9 && rd < 0.5 {
                w.push(format!("column {name:?} looks like a velocity: it follows {vname} (correlation {rs:.2}) while its derivative does not ({rd:.2}); check the header"));
            }
        }
    }
    let noise = noise_sigma(&log.theta_rad, true);
    if noise > MAX_THETA_NOISE_RAD {
        w.push(format!(
            "column \"theta\" has {:.1} mrad of sample-to-sample noise, more than {:.0} mrad: is a velocity or another signal under the theta header?",
            1e3 * noise,
            1e3 * MAX_THETA_NOISE_RAD
        ));
    }
    w
}

/// Pearson correlation, `None` if either series is (nearly) constant:
/// the warnings' column checks (plausible.rs) and the data checks here.
pub(crate) fn correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    (saa > 1e-18 && sbb > 1e-18).then(|| sab / (saa * sbb).sqrt())
}

/// The log's rate must be the profile's control rate (within 1 %): the
/// replay steps the model once per row.
pub fn check_rate_matches(log: &Log, control_period_s: f64) -> Result<(), DataError> {
    let log_s = log.period_s();
    if (log_s - control_period_s).abs() > 0.01 * control_period_s {
        return Err(DataError::RateMismatch { log_s, profile_s: control_period_s });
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
