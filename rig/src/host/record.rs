//! What the loop writes: one record per cycle into a sink (the crash-safe
//! log, or memory for the simulation harness), and the log's metadata.

use env_core::Model;

use crate::convert::AmpCoding;
use crate::host::config::HostConfig;
use crate::host::sampler::Sampler;
use crate::log::file::Meta;
use crate::log::record::Record;
use crate::log::writer::LogWriter;
use crate::policy::interface::Policy;

/// Where the loop's records go: the crash-safe [`LogWriter`], or memory
/// (the simulation harness, which checks every record of 10 000 runs).
pub trait RecordSink {
    fn append(&mut self, r: Record);
    /// Why the sink cannot take the run's records any more (a write
    /// error, the disk full): the loop stops the run on it, safely, rather
    /// than drive on unrecorded.
    fn failure(&self) -> Option<String> {
        None
    }
}

impl RecordSink for LogWriter {
    fn append(&mut self, r: Record) {
        LogWriter::append(self, r)
    }
    fn failure(&self) -> Option<String> {
        LogWriter::failure(self)
    }
}

impl RecordSink for Vec<Record> {
    fn append(&mut self, r: Record) {
        self.push(r)
    }
}

/// The record of a cycle (or of a frame drained in it), with the sampler's last sample.
#[allow(clippy::too_many_arguments)]
pub fn record(
    cycle: u64,
    t_s: f64,
    fl: u8,
    s: &Sampler,
    set_point_code: i32,
    command: f64,
    command_seq: u32,
    period_error_us: f64,
    compute_us: f64,
    frame_age_us: f32,
) -> Record {
    let f = &s.last_frame;
    Record {
        cycle,
        t_s,
        flags: fl,
        sensor_seq: s.last_seq.unwrap_or(0),
        rig_time_us: s.last_rig_time_us,
        encoder_counts: f.encoder_counts,
        adc_code: f.adc_angle_code,
        amp_readback_code: f.amp_readback_code,
        latched_set_point_code: f.latched_set_point_code,
        latched_command_seq: f.command_seq,
        status: f.status,
        fault: f.fault.to_u8(),
        obs: s.last_obs,
        command,
        set_point_code,
        command_seq,
        period_error_us: period_error_us as f32,
        compute_us: compute_us as f32,
        frame_age_us,
    }
}

/// Log metadata for a run.
pub fn run_meta(model: &Model, policy: &dyn Policy, rig: &str, profile_name: &str, cfg: &HostConfig) -> Meta {
    let coding = AmpCoding::from_model(model).ok();
    let mut m = Meta::new();
    m.insert("format".into(), "cartpend rig log v1".into());
    m.insert("policy".into(), policy.name());
    m.insert("rig".into(), rig.into());
    m.insert("profile".into(), profile_name.into());
    m.insert("actuation".into(), format!("{:?}", model.actuation).to_lowercase());
    m.insert("period_s".into(), model.period_s.to_string());
    m.insert("amp_units_per_code".into(), coding.map_or(f64::NAN, |c| c.units_per_code).to_string());
    m.insert("amp_limit".into(), model.amp.limit.to_string());
    m.insert("encoder_m_per_count".into(), model.sensors.encoder_m_per_count.to_string());
    m.insert("adc_lsb_v".into(), model.sensors.adc_lsb_v.to_string());
    m.insert("pot_rad_per_v".into(), model.sensors.pot_rad_per_v.to_string());
    m.insert("encoder_zero_counts".into(), cfg.calibration.encoder_zero_counts.to_string());
    m.insert("angle_offset_rad".into(), cfg.calibration.angle_offset_rad.to_string());
    m.insert("seconds".into(), cfg.seconds.to_string());
    m
}
