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
    // Sample order is distance past a reference, not the raw number: across
    // the wrap, u32::MAX was sampled before 0. With no frame acted on yet the
    // reference is half the range behind the first frame received.
    if let Some(base) = last_seq.or_else(|| fresh.first().map(|f| f.1.wrapping_sub(u32::MAX / 2))) {
        fresh.sort_by_key(|(_, seq, _, _)| seq.wrapping_sub(base));
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor(seq: u32) -> (Frame, Duration) {
        let s = SensorFrame { encoder_counts: seq as i32, ..SensorFrame::NONE };
        (Frame { seq, time_us: 0, msg: Message::Sensor(s) }, Duration::ZERO)
    }

    fn seqs(got: &[(Frame, Duration)], last: Option<u32>) -> Vec<u32> {
        select_fresh(got, last).iter().map(|f| f.1).collect()
    }

    #[test]
    fn fresh_frames_are_in_sample_order_across_the_wrap() {
        // Received out of order and once twice, straddling u32::MAX -> 0.
        let got: Vec<_> = [1, u32::MAX, 0, u32::MAX - 1, 0].into_iter().map(sensor).collect();
        let want = vec![u32::MAX - 1, u32::MAX, 0, 1];
        assert_eq!(seqs(&got, None), want);
        assert_eq!(seqs(&got, Some(u32::MAX - 2)), want);
        // What the host acted on already is not fresh.
        assert_eq!(seqs(&got, Some(u32::MAX)), vec![0, 1]);
    }

    #[test]
    fn fresh_frames_are_in_sample_order_away_from_the_wrap() {
        let got: Vec<_> = [12, 10, 11, 9].into_iter().map(sensor).collect();
        assert_eq!(seqs(&got, Some(9)), vec![10, 11, 12]);
        assert_eq!(seqs(&got, None), vec![9, 10, 11, 12]);
    }
}
