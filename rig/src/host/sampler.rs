//! The readings: each fresh sensor frame converted to an observation as
//! the simulator's sensor model converts one, with the last sample kept for
//! the next period's checks and for the log.

use std::time::Duration;

use crate::convert::RawToObservation;
use crate::link::frames::SensorFrame;

/// The conversion state and the last sample.
pub struct Sampler {
    convert: RawToObservation,
    pub last_seq: Option<u32>,
    pub last_obs: [f64; 4],
    pub last_frame: SensorFrame,
    pub last_rig_time_us: u64,
    /// When the last sample arrived, on the host's clock.
    pub last_at: Duration,
}

/// One fresh sample taken: how far it came after the previous one, and
/// the observation before it (for the spike check).
pub struct Taken {
    /// Periods since the previous sample (1, or more after lost frames).
    pub gap: u32,
    /// The first sample of the run: nothing to compare it with.
    pub first: bool,
    pub prev_obs: [f64; 4],
    pub obs: [f64; 4],
}

impl Sampler {
    pub fn new(convert: RawToObservation) -> Sampler {
        Sampler { convert, last_seq: None, last_obs: [0.0; 4], last_frame: SensorFrame::NONE, last_rig_time_us: 0, last_at: Duration::ZERO }
    }

    /// Converts one fresh sample (`select_fresh`'s order) and keeps it.
    pub fn take(&mut self, fresh: &(SensorFrame, u32, u64, Duration)) -> Taken {
        let (s, seq, rig_us, at) = fresh;
        let gap = self.last_seq.map_or(1, |l| seq.wrapping_sub(l));
        let prev_obs = self.last_obs;
        let first = self.last_seq.is_none();
        let obs = self.convert.observe(s.encoder_counts as i64, s.adc_angle_code as i64, gap);
        self.last_seq = Some(*seq);
        self.last_obs = obs;
        self.last_frame = *s;
        self.last_rig_time_us = *rig_us;
        self.last_at = *at;
        Taken { gap, first, prev_obs, obs }
    }
}
