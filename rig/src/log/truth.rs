//! The virtual rig's true states (`cartpend-rig virtual-rig --truth FILE`):
//! what no host log can hold, since a host sees only the sensors. One CSV
//! row per rig tick and episode; tick `k` is the sample the rig sent with
//! sequence number `k + 1`, at rig time `k` periods, so a host log's
//! readings find their true state by sequence number.

use std::path::Path;

use crate::error::{Error, Result};

/// The truth file's columns.
pub const TRUTH_HEADER: &str = "episode,tick,rig_time_s,x_m,x_dot_m_s,theta_rad,theta_dot_rad_s,latched_command,latched_seq";

/// The state of the simulated rig at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// Episode of the virtual rig (one per host session), from 0.
    pub episode: u32,
    pub tick: u64,
    pub rig_time_s: f64,
    /// `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
    pub state: [f64; 4],
    /// The command the simulator was driven by over the tick (A or V; 0 when cut).
    pub latched_command: f64,
    /// Sequence number of the command frame latched (0: none).
    pub latched_seq: u32,
}

impl TruthRow {
    /// The sensor sequence number of the sample the rig sent at this tick.
    pub fn sensor_seq(&self) -> u32 {
        (self.tick + 1) as u32
    }
}

/// The rows as the truth file's CSV text (full precision: `{}` of an f64 reads back exactly).
pub fn truth_csv(rows: &[TruthRow]) -> String {
    let mut s = String::with_capacity(rows.len() * 120 + TRUTH_HEADER.len() + 1);
    s.push_str(TRUTH_HEADER);
    s.push('\n');
    for r in rows {
        let [x, xd, th, thd] = r.state;
        s.push_str(&format!("{},{},{},{x},{xd},{th},{thd},{},{}\n", r.episode, r.tick, r.rig_time_s, r.latched_command, r.latched_seq));
    }
    s
}

/// Episode `episode`'s rows of the truth file at `path`.
pub fn read_truth(path: &Path, episode: u32) -> Result<Vec<TruthRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(format!("cannot read truth file {}", path.display()), e))?;
    let field = || format!("--truth {}", path.display());
    let mut lines = text.lines();
    if lines.next() != Some(TRUTH_HEADER) {
        return Err(Error::config(field(), format!("not a truth file of `cartpend-rig virtual-rig --truth` (its header is {TRUTH_HEADER})")));
    }
    let mut rows = Vec::new();
    let mut episodes = std::collections::BTreeSet::new();
    for (i, line) in lines.enumerate() {
        let row = parse_row(line).map_err(|m| Error::config(field(), format!("line {}: {m}", i + 2)))?;
        episodes.insert(row.episode);
        if row.episode == episode {
            rows.push(row);
        }
    }
    if rows.is_empty() {
        return Err(Error::config("--truth-episode", format!("{episode}: the truth file holds episodes {episodes:?}")));
    }
    Ok(rows)
}

fn parse_row(line: &str) -> std::result::Result<TruthRow, String> {
    let cols: Vec<&str> = line.split(',').collect();
    if cols.len() != 9 {
        return Err(format!("{} columns, expected 9", cols.len()));
    }
    let num = |i: usize| -> std::result::Result<f64, String> {
        let v: f64 = cols[i].parse().map_err(|e| format!("column {}: `{}`: {e}", i + 1, cols[i]))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("column {}: {v} is not a finite number", i + 1))
        }
    };
    let int = |i: usize| -> std::result::Result<u64, String> { cols[i].parse().map_err(|e| format!("column {}: `{}`: {e}", i + 1, cols[i])) };
    Ok(TruthRow {
        episode: int(0)? as u32,
        tick: int(1)?,
        rig_time_s: num(2)?,
        state: [num(3)?, num(4)?, num(5)?, num(6)?],
        latched_command: num(7)?,
        latched_seq: int(8)? as u32,
    })
}
