//! The command round trip, measured from the rig's echo: each sensor frame
//! names the command it latched (`command_seq`), so the host sees how long
//! after a sample the command answering it drove the motor. A slow link
//! goes unseen by the deadline check, which only times the host (issue 34:
//! a 100 ms link delay gave a 21-period round trip and "deadline misses: 0").
//!
//! A command's round trip is counted in the rig's time: from the sample it
//! answers, plus the time the host held that sample before sending (the
//! host's own lateness is the deadline check's), to the first sample that
//! shows it (or a newer one) latched; a command not yet latched counts its
//! age so far. So a host stall, whether the frames wait in its socket or
//! the host waits before sending, adds nothing; a delay on the link, either
//! way, or a rig that latches late, does. The bound is the sensor timeout
//! plus one period: a command may take as long to reach the motor as a
//! reading may to reach the host.

use std::collections::VecDeque;
use std::time::Duration;

use crate::link::protocol::seq_after;

/// Commands kept waiting for their echo at most (about 20 s at 200 Hz):
/// the bound stops a run long before.
const MAX_PENDING: usize = 4096;

/// A command sent and not yet seen latched.
#[derive(Debug, Clone, Copy)]
struct Pending {
    seq: u32,
    /// When it was sent, on the rig's clock (us).
    sent_rig_us: f64,
}

/// The commands in flight and the longest round trip seen.
#[derive(Debug)]
pub struct RoundTrip {
    pending: VecDeque<Pending>,
    bound_us: f64,
    /// The longest round trip seen, us.
    pub max_us: f64,
}

impl RoundTrip {
    pub fn new(bound_s: f64) -> RoundTrip {
        RoundTrip { pending: VecDeque::new(), bound_us: bound_s * 1e6, max_us: 0.0 }
    }

    /// The bound, s.
    pub fn bound_s(&self) -> f64 {
        self.bound_us * 1e-6
    }

    /// Command `seq` went out at host time `sent_at`, answering the sample
    /// taken at rig time `sample_rig_us` and received at host time `sample_at`.
    pub fn sent(&mut self, seq: u32, sample_rig_us: u64, sample_at: Duration, sent_at: Duration) {
        let held_us = sent_at.saturating_sub(sample_at).as_secs_f64() * 1e6;
        if self.pending.len() >= MAX_PENDING {
            self.pending.pop_front();
        }
        self.pending.push_back(Pending { seq, sent_rig_us: sample_rig_us as f64 + held_us });
    }

    /// A sample taken at rig time `rig_us` showing command `latched_seq`
    /// latched (0: none yet): the round trip it shows, us, when above the
    /// bound (the longest of the commands it confirms, and the age of the
    /// oldest one still in flight).
    pub fn echo(&mut self, rig_us: u64, latched_seq: u32) -> Option<f64> {
        let now = rig_us as f64;
        let mut worst: f64 = 0.0;
        while let Some(p) = self.pending.front() {
            if latched_seq == 0 || !(latched_seq == p.seq || seq_after(latched_seq, p.seq)) {
                break;
            }
            worst = worst.max(now - p.sent_rig_us);
            self.pending.pop_front();
        }
        if let Some(p) = self.pending.front() {
            worst = worst.max(now - p.sent_rig_us);
        }
        self.max_us = self.max_us.max(worst);
        (worst > self.bound_us).then_some(worst)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 5000;

    fn at(us: u64) -> Duration {
        Duration::from_micros(us)
    }

    #[test]
    fn a_command_latched_at_the_next_tick_takes_a_period_at_most() {
        let mut rt = RoundTrip::new(0.02);
        for k in 1..100u64 {
            // Sample k at k P, received 0.3 ms later, answered 0.2 ms after that.
            assert_eq!(rt.echo(k * P, k as u32 - 1), None);
            rt.sent(k as u32, k * P, at(k * P + 300), at(k * P + 500));
        }
        assert!(rt.max_us <= P as f64, "{}", rt.max_us);
    }

    #[test]
    fn a_slow_link_exceeds_the_bound_and_a_host_that_held_the_sample_does_not() {
        // Commands latched 20 periods after their sample: over a 20 ms bound once 4 periods pass.
        let mut rt = RoundTrip::new(0.02);
        let mut over = None;
        for k in 1..40u64 {
            let latched = k.saturating_sub(20) as u32;
            if let Some(us) = rt.echo(k * P, latched) {
                over.get_or_insert((k, us));
            }
            rt.sent(k as u32, k * P, at(k * P + 100), at(k * P + 200));
        }
        let (k, us) = over.expect("a stop");
        assert!(k <= 6 && us > 20_000.0, "k {k}, {us} us");
        // A host that held sample 1 for 10 periods before answering: the rig latched it at once.
        let mut rt = RoundTrip::new(0.02);
        rt.sent(1, P, at(P), at(11 * P));
        assert_eq!(rt.echo(12 * P, 1), None);
        assert!(rt.max_us <= P as f64);
    }
}
