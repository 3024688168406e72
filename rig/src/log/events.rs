//! The events of a run, as Foxglove's Log panel shows them (`/events`,
//! `foxglove.Log`): its start, status changes, faults, lost sensor frames,
//! runs of missed deadlines, the stop. Found record by record
//! ([`EventTracker`]), so the live stream tells them as they happen and the
//! MCAP export ([`events`]) finds the same ones in the log afterwards.

use serde_json::{json, Value};

use crate::link::frames::{status, FaultCode};
use crate::log::channels::host_ns;
use crate::log::file::{LogContents, Meta};
use crate::log::record::{flags, Record};
use crate::log::samples::{next_seq, prev_seq, seq_steps};

/// `foxglove.Log` levels.
pub mod level {
    pub const INFO: u8 = 2;
    pub const WARNING: u8 = 3;
    pub const ERROR: u8 = 4;
}

/// One event of a run, as the Log panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    pub t_ns: u64,
    pub level: u8,
    pub message: String,
}

impl Event {
    /// The `foxglove.Log` message.
    pub fn to_json(&self) -> Value {
        let (sec, nsec) = (self.t_ns / 1_000_000_000, self.t_ns % 1_000_000_000);
        json!({ "timestamp": { "sec": sec, "nsec": nsec }, "level": self.level, "message": self.message, "name": "cartpend-rig", "file": "", "line": 0 })
    }
}

/// Status bits worth an event when they change, with what they mean.
const STATUS_EVENTS: [(u16, &str, u8); 5] = [
    (status::ENABLED, "motor enabled", level::INFO),
    (status::WATCHDOG, "rig watchdog fired (no command for 3 periods, output zeroed)", level::WARNING),
    (status::SOFT_LIMIT, "soft-limit switch cuts the motor", level::WARNING),
    (status::RAIL_END, "cart at a rail end", level::ERROR),
    (status::FAULT, "rig fault latched", level::ERROR),
];

/// The run's first event: what runs where, from the log header.
pub fn start_event(meta: &Meta) -> Event {
    let m = |k: &str| meta.get(k).map_or("?", String::as_str);
    Event {
        t_ns: 0,
        level: level::INFO,
        message: format!("run: policy {} on {} (profile {}, {} drive), {} s", m("policy"), m("rig"), m("profile"), m("actuation"), m("seconds")),
    }
}

/// Finds the events in a run's records as they come.
#[derive(Debug, Default, Clone)]
pub struct EventTracker {
    /// The last sensor frame.
    prev: Option<Record>,
    /// The first cycle of the run of missed deadlines under way.
    missed_from: Option<Record>,
    /// The last cycle.
    last_cycle: Option<Record>,
}

impl EventTracker {
    /// The events record `r` makes, after those before it.
    pub fn on_record(&mut self, r: &Record, ev: &mut Vec<Event>) {
        if r.has(flags::FRESH) {
            sample_events(ev, self.prev.as_ref(), r);
            self.prev = Some(*r);
        }
        if r.has(flags::CYCLE) {
            match (r.has(flags::MISSED), self.missed_from) {
                (true, None) => self.missed_from = Some(*r),
                (false, Some(first)) => {
                    ev.push(missed_event(&first, r.cycle - first.cycle));
                    self.missed_from = None;
                }
                _ => {}
            }
            if r.has(flags::STOP) {
                ev.push(Event { t_ns: host_ns(r.t_s), level: level::WARNING, message: format!("stop at cycle {}: command {}, motor disabled", r.cycle, r.command) });
            }
            self.last_cycle = Some(*r);
        }
    }

    /// The events left at the end: a run of missed deadlines still under way.
    pub fn finish(&mut self, ev: &mut Vec<Event>) {
        if let (Some(first), Some(last)) = (self.missed_from.take(), self.last_cycle) {
            ev.push(missed_event(&first, last.cycle - first.cycle + 1));
        }
    }
}

/// The run's events, in time order: its start, what [`EventTracker`]
/// finds, and a log that ends without a stop or was damaged.
pub fn events(log: &LogContents) -> Vec<Event> {
    let mut ev = vec![start_event(&log.meta)];
    let mut tracker = EventTracker::default();
    for r in &log.records {
        tracker.on_record(r, &mut ev);
    }
    tracker.finish(&mut ev);
    end_events(&mut ev, log);
    ev.sort_by_key(|e| e.t_ns);
    ev
}

fn missed_event(first: &Record, n: u64) -> Event {
    Event { t_ns: host_ns(first.t_s), level: level::WARNING, message: format!("{n} deadline(s) missed from cycle {}", first.cycle) }
}

/// Events of a sample against the one before: status bits, fault code, lost frames.
fn sample_events(ev: &mut Vec<Event>, prev: Option<&Record>, r: &Record) {
    let t_ns = host_ns(r.t_s);
    let before = prev.map_or(0, |p| p.status);
    for (bit, what, lvl) in STATUS_EVENTS {
        let (was, is) = (before & bit != 0, r.status & bit != 0);
        if was != is {
            let (lvl, message) = if is { (lvl, what.to_string()) } else { (level::INFO, format!("no longer: {what}")) };
            ev.push(Event { t_ns, level: lvl, message });
        }
    }
    if r.fault != 0 && prev.map_or(true, |p| p.fault != r.fault) {
        ev.push(Event { t_ns, level: level::ERROR, message: format!("rig fault: {:?} (code {})", FaultCode::from_u8(r.fault), r.fault) });
    }
    if let Some(p) = prev {
        // Across a wrap too (0 is never sent: u32::MAX to 1 loses none).
        let gap = seq_steps(p.sensor_seq, r.sensor_seq);
        if gap > 1 {
            let (first, last) = (next_seq(p.sensor_seq), prev_seq(r.sensor_seq));
            ev.push(Event { t_ns, level: level::WARNING, message: format!("{} sensor frame(s) lost (seq {first} to {last})", gap - 1) });
        }
    }
}

/// A log without a stop record, and what the reader skipped.
fn end_events(ev: &mut Vec<Event>, log: &LogContents) {
    let end_ns = log.records.last().map_or(0, |r| host_ns(r.t_s));
    if !log.records.iter().any(|r| r.has(flags::STOP)) {
        ev.push(Event { t_ns: end_ns, level: level::ERROR, message: "the log ends without a stop record (the host was killed, or the log was cut)".into() });
    }
    if log.corrupt > 0 || log.torn_bytes > 0 {
        ev.push(Event {
            t_ns: end_ns,
            level: level::WARNING,
            message: format!("the log had {} corrupt record(s) (skipped) and {} torn byte(s) at its end", log.corrupt, log.torn_bytes),
        });
    }
}

