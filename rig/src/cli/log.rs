//! `cartpend-rig log`: a run log exported (CSV for sim-vs-real, MCAP for
//! Foxglove) or summarised.

use std::path::{Path, PathBuf};

use clap::Subcommand;

use crate::error::{Error, Result};
use crate::log::csv::log_to_csv;
use crate::log::file::{read_log, LogContents};
use crate::log::mcap::export_mcap;
use crate::log::output::{check_output, put, write_new_file};
use crate::log::record::flags;
use crate::log::truth::read_truth;
use crate::timing::say_stdout;

#[derive(Subcommand)]
pub(crate) enum LogCmd {
    /// Write a log as CSV (t,u,x,theta,x_dot,theta_dot,...), the sim-vs-real
    /// input, and/or as MCAP, the file Foxglove opens (readings, commands
    /// sent and latched, stops and events, run metadata; JSON schemas).
    Export {
        log: PathBuf,
        #[arg(long)]
        csv: Option<PathBuf>,
        #[arg(long)]
        mcap: Option<PathBuf>,
        /// The virtual rig's true states (`virtual-rig --truth FILE`): the
        /// MCAP gets them on `/sim/true_state`, matched by sensor sequence.
        #[arg(long, value_name = "FILE", requires = "mcap")]
        truth: Option<PathBuf>,
        /// The truth file's episode this log is (one per host session, from 0).
        #[arg(long, default_value_t = 0, requires = "truth")]
        truth_episode: u32,
    },
    /// Print what a log holds.
    Info { log: PathBuf },
}

pub(crate) fn log_cmd(cmd: LogCmd) -> Result<bool> {
    match cmd {
        LogCmd::Export { log, csv, mcap, truth, truth_episode } => export(&log, csv.as_deref(), mcap.as_deref(), truth.as_deref(), truth_episode),
        LogCmd::Info { log } => info(&log),
    }
}

/// Every output is checked before anything is written, so that a bad one
/// leaves the others unwritten too.
fn export(log_path: &Path, csv: Option<&Path>, mcap: Option<&Path>, truth: Option<&Path>, episode: u32) -> Result<bool> {
    if csv.is_none() && mcap.is_none() {
        return Err(Error::config("log export", "give --csv OUT.csv and/or --mcap OUT.mcap"));
    }
    let mut inputs = vec![log_path];
    inputs.extend(truth);
    for (option, out) in [("--csv", csv), ("--mcap", mcap)] {
        if let Some(out) = out {
            check_output(option, out, &inputs)?;
        }
    }
    let l = read_log(log_path)?;
    let truth = truth.map(|p| read_truth(p, episode).map(|rows| (rows, p))).transpose()?;
    if let Some(out) = csv {
        let text = log_to_csv(&l)?;
        write_new_file("--csv", out, &inputs, |w| put(w, text.as_bytes(), "--csv", out))?;
        say_stdout(&format!("{} records ({} torn bytes, {} corrupt) -> {}", l.records.len(), l.torn_bytes, l.corrupt, out.display()));
    }
    if let Some(out) = mcap {
        let s = export_mcap(&l, log_path, truth.as_ref().map(|(rows, p)| (rows.as_slice(), *p)), out)?;
        let per: Vec<String> = s.messages.iter().map(|(t, n)| format!("{t} {n}")).collect();
        say_stdout(&format!("{} messages ({}) -> {}", s.total(), per.join(", "), out.display()));
    }
    Ok(true)
}

fn info(log_path: &Path) -> Result<bool> {
    let l: LogContents = read_log(log_path)?;
    if l.meta_damaged {
        say_stdout("warning: the header's metadata fails its CRC (a damaged byte): the values below may be wrong; the records are read on their own CRCs");
    }
    for (k, v) in &l.meta {
        say_stdout(&format!("{k} = {v}"));
    }
    say_stdout(&format!("records: {}, corrupt: {}, torn bytes at the end: {}", l.records.len(), l.corrupt, l.torn_bytes));
    if let Some(r) = l.records.last() {
        let stop = if r.has(flags::STOP) { "stop" } else { "no stop" };
        say_stdout(&format!("last record: cycle {}, t {:.3} s, {stop}, command {}", r.cycle, r.t_s, r.command));
    }
    Ok(true)
}
