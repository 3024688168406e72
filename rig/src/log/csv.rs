//! A log as CSV: one row per sensor sample, the input of sim-vs-real
//! (`cartpend sysid`).

use crate::error::Result;
use crate::log::file::LogContents;
use crate::log::record::{flags, Record};
use crate::log::samples::samples_in_order;

/// The CSV columns, `t,u,x,theta,x_dot,theta_dot` first (what sim-vs-real reads).
pub const CSV_HEADER: &str = "t,u,x,theta,x_dot,theta_dot,u_sent,sensor_seq,encoder_counts,adc_code,amp_readback,status,fault,cycle,acted,period_error_us,compute_us,frame_age_us,deadline_missed,stop,u_known";

/// One row per sensor sample, in sample order, at the rig's fixed rate:
/// `t` is the rig's sample time (s, from the first sample), `u` the command
/// the rig latched at the next sample, i.e. the one that drove the motor from
/// `t` to `t + Ts` (report units: A or V), `x .. theta_dot` the observation.
/// A lost sample leaves a gap in `t`. Samples are in the rig's sequence
/// order across a wrap of its number; a log whose rig clock goes back is
/// an error. `u_sent` is what the host sent in
/// answer to this sample (empty if it did not act on it). `u_known` is 1
/// where `u` was read back from the rig's next sample, and 0 where that
/// sample was lost: `u` is then the command the host sent, which the rig
/// may have latched a period late or not at all (a replay of such a row is
/// not exact). The stop cycle without a sample of its own gets one last row
/// with the last sample's readings, `u` 0, `u_known` 0 and `stop` 1.
pub fn log_to_csv(log: &LogContents) -> Result<String> {
    let scale = log.meta_f64("amp_units_per_code")?;
    let samples = samples_in_order(log)?;
    let t0 = samples.first().map(|s| s.rec.rig_time_us).unwrap_or(0);
    let mut s = String::with_capacity(samples.len() * 160);
    s.push_str(CSV_HEADER);
    s.push('\n');
    // The stop cycle's zero command may answer a sample, or none (timeout).
    let mut last_row: Option<(f64, &Record)> = None;
    for (i, sample) in samples.iter().enumerate() {
        let r = sample.rec;
        let next = samples.get(i + 1).filter(|n| n.seq == sample.seq + 1).map(|n| n.rec);
        let acted = r.has(flags::CYCLE);
        let (u, known) = match next {
            Some(n) => (n.latched_set_point_code as f64 * scale, true),
            // The last sample, or one before a lost one: what the host sent
            // (zero on a stop).
            None if acted => (r.command, false),
            None => (f64::NAN, false),
        };
        if u.is_nan() {
            continue;
        }
        let t = sample.since_us(t0) as f64 * 1e-6;
        last_row = Some((t, r));
        csv_row(&mut s, t, u, r, acted, known);
    }
    if let Some(stop) = stop_without_sample(log) {
        // The stop cycle had no fresh sample (a lost or late frame): its zero
        // command still ends the run, one row at the stop cycle's time.
        let period_s = log.meta_f64("period_s").unwrap_or(0.005);
        let t = match last_row {
            Some((t, r)) => t + ((stop.t_s - cycle_time_of(log, r)) / period_s).round().max(1.0) * period_s,
            None => 0.0,
        };
        csv_row(&mut s, t, 0.0, stop, true, false);
    }
    Ok(s)
}

/// The stop cycle's record when it carries no fresh sample (so it has no row of its own).
fn stop_without_sample(log: &LogContents) -> Option<&Record> {
    log.records.iter().rev().find(|r| r.has(flags::CYCLE)).filter(|r| r.has(flags::STOP) && !r.has(flags::FRESH))
}

/// The host time of the cycle that received sample `r`, s.
fn cycle_time_of(log: &LogContents, r: &Record) -> f64 {
    log.records.iter().find(|c| c.cycle == r.cycle && c.has(flags::CYCLE)).map_or(r.t_s, |c| c.t_s)
}

fn csv_row(s: &mut String, t: f64, u: f64, r: &Record, acted: bool, u_known: bool) {
    {
        let [x, xd, th, thd] = r.obs;
        let sent = if acted { format!("{}", r.command) } else { String::new() };
        s.push_str(&format!(
            "{t},{u},{x},{th},{xd},{thd},{sent},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.sensor_seq,
            r.encoder_counts,
            r.adc_code,
            r.amp_readback_code,
            r.status,
            r.fault,
            r.cycle,
            acted as u8,
            r.period_error_us,
            r.compute_us,
            r.frame_age_us,
            r.has(flags::MISSED) as u8,
            r.has(flags::STOP) as u8,
            u_known as u8,
        ));
    }
}
