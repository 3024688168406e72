//! One record of the run log: a host cycle (or a sensor frame drained in
//! the same cycle), [`RECORD_LEN`] bytes with its own CRC-32, so that a torn
//! or damaged record is found and skipped on its own.

/// Bytes per record, CRC included.
pub const RECORD_LEN: usize = 120;
pub(crate) const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Record flag bits.
pub mod flags {
    /// The record carries a sensor frame received since the previous record.
    pub const FRESH: u8 = 1 << 0;
    /// A host cycle (the loop ran, the policy was asked or the command held).
    /// Without it, the record is an older frame drained in the same cycle as
    /// a newer one: logged so that no sample is lost, but not acted upon.
    pub const CYCLE: u8 = 1 << 1;
    /// The cycle missed its deadline.
    pub const MISSED: u8 = 1 << 2;
    /// The stop cycle: the command is zero and the motor disabled.
    pub const STOP: u8 = 1 << 3;
}

/// One cycle (or one drained sensor frame) of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    /// Host cycle index since the run started.
    pub cycle: u64,
    /// Host time of the cycle's scheduled start, s since the run started.
    pub t_s: f64,
    pub flags: u8,
    // The sensor frame (the last one received if not FRESH).
    pub sensor_seq: u32,
    pub rig_time_us: u64,
    pub encoder_counts: i32,
    pub adc_code: i32,
    pub amp_readback_code: i32,
    pub latched_set_point_code: i32,
    pub latched_command_seq: u32,
    pub status: u16,
    pub fault: u8,
    /// Converted observation `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
    pub obs: [f64; 4],
    /// Command sent, after the limit clamp and coding (A or V).
    pub command: f64,
    pub set_point_code: i32,
    pub command_seq: u32,
    /// Wake-up minus scheduled start, us.
    pub period_error_us: f32,
    /// Wake-up to command sent, us.
    pub compute_us: f32,
    /// Arrival of the sensor frame to the cycle's wake-up, us.
    pub frame_age_us: f32,
}

impl Record {
    pub fn has(&self, flag: u8) -> bool {
        self.flags & flag != 0
    }

    pub fn to_bytes(&self) -> [u8; RECORD_LEN] {
        let mut b = [0u8; RECORD_LEN];
        let mut w = Cursor { b: &mut b, i: 0 };
        w.put(&self.cycle.to_le_bytes());
        w.put(&self.t_s.to_le_bytes());
        w.put(&[self.flags, self.fault]);
        w.put(&self.status.to_le_bytes());
        w.put(&self.sensor_seq.to_le_bytes());
        w.put(&self.rig_time_us.to_le_bytes());
        w.put(&self.encoder_counts.to_le_bytes());
        w.put(&self.adc_code.to_le_bytes());
        w.put(&self.amp_readback_code.to_le_bytes());
        w.put(&self.latched_set_point_code.to_le_bytes());
        w.put(&self.latched_command_seq.to_le_bytes());
        for v in self.obs {
            w.put(&v.to_le_bytes());
        }
        w.put(&self.command.to_le_bytes());
        w.put(&self.set_point_code.to_le_bytes());
        w.put(&self.command_seq.to_le_bytes());
        w.put(&self.period_error_us.to_le_bytes());
        w.put(&self.compute_us.to_le_bytes());
        w.put(&self.frame_age_us.to_le_bytes());
        let crc = CRC32.checksum(&b[..RECORD_LEN - 4]);
        b[RECORD_LEN - 4..].copy_from_slice(&crc.to_le_bytes());
        b
    }

    /// `None` if the CRC does not hold.
    pub fn from_bytes(b: &[u8; RECORD_LEN]) -> Option<Record> {
        let crc = u32::from_le_bytes(b[RECORD_LEN - 4..].try_into().ok()?);
        if CRC32.checksum(&b[..RECORD_LEN - 4]) != crc {
            return None;
        }
        let mut r = Reader { b, i: 0 };
        let mut rec = Record { cycle: u64::from_le_bytes(r.take()), t_s: f64::from_le_bytes(r.take()), ..Default::default() };
        let [fl, fa] = r.take::<2>();
        rec.flags = fl;
        rec.fault = fa;
        rec.status = u16::from_le_bytes(r.take());
        rec.sensor_seq = u32::from_le_bytes(r.take());
        rec.rig_time_us = u64::from_le_bytes(r.take());
        rec.encoder_counts = i32::from_le_bytes(r.take());
        rec.adc_code = i32::from_le_bytes(r.take());
        rec.amp_readback_code = i32::from_le_bytes(r.take());
        rec.latched_set_point_code = i32::from_le_bytes(r.take());
        rec.latched_command_seq = u32::from_le_bytes(r.take());
        for i in 0..4 {
            rec.obs[i] = f64::from_le_bytes(r.take());
        }
        rec.command = f64::from_le_bytes(r.take());
        rec.set_point_code = i32::from_le_bytes(r.take());
        rec.command_seq = u32::from_le_bytes(r.take());
        rec.period_error_us = f32::from_le_bytes(r.take());
        rec.compute_us = f32::from_le_bytes(r.take());
        rec.frame_age_us = f32::from_le_bytes(r.take());
        Some(rec)
    }
}

struct Cursor<'a> {
    b: &'a mut [u8; RECORD_LEN],
    i: usize,
}

impl Cursor<'_> {
    fn put(&mut self, v: &[u8]) {
        self.b[self.i..self.i + v.len()].copy_from_slice(v);
        self.i += v.len();
    }
}

struct Reader<'a> {
    b: &'a [u8; RECORD_LEN],
    i: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&self.b[self.i..self.i + N]);
        self.i += N;
        a
    }
}
