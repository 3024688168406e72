//! What frames mean to the two sides of the link, beyond their layout
//! (docs/rig-protocol.md, "Timing and semantics"): which sensor frames are
//! fresh, which command is the newest, how a stop is sent. Shared by the
//! host loop, the start-up and the virtual rig, so that all of them read a
//! duplicated or reordered frame the same way.

use std::time::Duration;

use crate::link::framed::Link;
use crate::link::frames::{CommandFrame, Frame, Message, SensorFrame};

/// How many times a stop command is sent (the rig latches the newest; the
/// repeats cover a lost datagram).
pub const STOP_REPEATS: usize = 3;

/// Zeroes the command and disables the motor: the stop command, sent
/// [`STOP_REPEATS`] times, each attempted even when one fails (a link error
/// must not keep the others from going out). The one safe stop of the host
/// loop and the start-up. Returns the sequence number of the last one sent.
pub fn safe_stop(link: &mut Link, sensor_seq: u32) -> Option<u32> {
    let cmd = Message::Command(CommandFrame { set_point_code: 0, enable: false, sensor_seq });
    let mut last = None;
    for _ in 0..STOP_REPEATS {
        if let Ok(s) = link.send(cmd) {
            last = Some(s);
        }
    }
    last
}

/// The fresh sensor frames (newer than `last_seq`) among those received,
/// in sample order, each once: what the host acts on. Shared by the host
/// loop and the start-up, so that both read a duplicated or reordered
/// frame the same way.
pub fn select_fresh(got: &[(Frame, Duration)], last_seq: Option<u32>) -> Vec<(SensorFrame, u32, u64, Duration)> {
    let mut fresh: Vec<_> = got
        .iter()
        .filter_map(|(f, at)| match f.msg {
            Message::Sensor(s) if last_seq.is_none_or(|l| seq_after(f.seq, l)) => Some((s, f.seq, f.time_us, *at)),
            _ => None,
        })
        .collect();
    fresh.sort_by_key(|(_, seq, _, _)| *seq);
    fresh.dedup_by_key(|(_, seq, _, _)| *seq);
    fresh
}

/// Whether sequence number `a` comes after `b` (wrapping).
pub fn seq_after(a: u32, b: u32) -> bool {
    let d = a.wrapping_sub(b);
    d != 0 && d < u32::MAX / 2
}

/// How far back (in sequence numbers) a command counts as older than the
/// latched one; beyond it a lower number is a new host starting over.
pub const REORDER_WINDOW: u32 = 1000;

/// Whether command `seq` is older than the latched `latched` (wrapping):
/// such a command arrived late, overtaken by a newer one, and is dropped.
pub fn is_older(seq: u32, latched: u32) -> bool {
    let d = latched.wrapping_sub(seq);
    latched != 0 && d != 0 && d <= REORDER_WINDOW
}
