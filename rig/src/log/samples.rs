//! The sensor samples of a log in the rig's order, for the exports.
//!
//! The rig's sequence number is a u32 that wraps (0 is never used, so
//! `u32::MAX` is followed by 1), and the host may log a late frame after a
//! newer one. Sorting by the raw number put the samples after a wrap before
//! those ahead of it (issue 34: `log export` reordered rows); here each is
//! placed by its distance from the one logged before it, which a wrap does
//! not change. The rig's clock is monotonic by the protocol: a sample whose
//! time goes back (a rig that restarted, a broken clock) is an error naming
//! it, not a time 2^64 us later (t = 18446744073709.5 s, an unsigned
//! underflow).

use crate::error::{Error, Result};
use crate::log::file::LogContents;
use crate::log::record::{flags, Record};

/// One sample: its record and its sequence number unwrapped (counted on
/// from the first sample's).
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    pub rec: &'a Record,
    pub seq: i64,
}

impl Sample<'_> {
    /// The rig's sample time, us after `t0_us` (a time before it is an error, see [`samples_in_order`]).
    pub fn since_us(&self, t0_us: u64) -> u64 {
        self.rec.rig_time_us.saturating_sub(t0_us)
    }
}

/// The log's fresh samples, each once, in sequence order across wraps;
/// an error if the rig's clock goes back from one to the next.
pub fn samples_in_order(log: &LogContents) -> Result<Vec<Sample<'_>>> {
    let mut out: Vec<Sample<'_>> = Vec::new();
    let mut prev: Option<(u32, i64)> = None;
    for rec in log.records.iter().filter(|r| r.has(flags::FRESH)) {
        let seq = match prev {
            None => 0,
            Some((p, pu)) => pu + seq_steps(p, rec.sensor_seq),
        };
        prev = Some((rec.sensor_seq, seq));
        out.push(Sample { rec, seq });
    }
    out.sort_by_key(|s| s.seq);
    out.dedup_by_key(|s| s.seq);
    for w in out.windows(2) {
        let (a, b) = (w[0].rec, w[1].rec);
        if b.rig_time_us < a.rig_time_us {
            return Err(Error::Log(format!(
                "the rig's clock goes back: sample seq {} (cycle {}) has rig time {} us, the sample before it (seq {}) {} us; \
                 the rig's time must grow with its sequence number (did the rig restart within the run?)",
                b.sensor_seq, b.cycle, b.rig_time_us, a.sensor_seq, a.rig_time_us
            )));
        }
    }
    Ok(out)
}

/// The sequence number after `s` (0 is never sent).
pub(crate) fn next_seq(s: u32) -> u32 {
    s.checked_add(1).unwrap_or(1)
}

/// The sequence number before `s` (0 is never sent).
pub(crate) fn prev_seq(s: u32) -> u32 {
    if s <= 1 {
        u32::MAX
    } else {
        s - 1
    }
}

/// Steps from sequence number `a` to `b`, signed (a late frame is behind),
/// across a wrap, where 0 is skipped: `u32::MAX` to 1 is one step.
pub fn seq_steps(a: u32, b: u32) -> i64 {
    let d = b.wrapping_sub(a) as i32 as i64;
    // A step across the wrap passes 0, which no frame carries.
    if d > 0 && b < a {
        d - 1
    } else if d < 0 && b > a {
        d + 1
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::seq_steps;

    #[test]
    fn steps_across_the_wrap_skip_zero() {
        assert_eq!(seq_steps(5, 6), 1);
        assert_eq!(seq_steps(6, 5), -1);
        assert_eq!(seq_steps(u32::MAX, 1), 1);
        assert_eq!(seq_steps(1, u32::MAX), -1);
        assert_eq!(seq_steps(u32::MAX - 1, 2), 3);
        assert_eq!(seq_steps(7, 7), 0);
    }
}
