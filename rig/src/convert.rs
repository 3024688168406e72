//! Raw rig readings to observations and commands to set-point codes.
//!
//! The host converts the encoder count and the ADC code with the very
//! functions of the simulator's sensor model (`env_core::sensors`), so an
//! observation from the rig and one from the simulator are computed alike,
//! bit for bit when the calibration is neutral.

use env_core::sensors::{wrap_angle, Observation, SensorMemory, Sensors};
use env_core::Model;

use crate::error::{Error, Result};

/// Where the rig's raw zero points are: found by homing and re-zeroing.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Calibration {
    /// Encoder count at the track centre (x = 0).
    pub encoder_zero_counts: i64,
    /// Potentiometer angle read with the pendulum upright (subtracted).
    pub angle_offset_rad: f64,
}

/// Raw readings to the measured observation `[x, x_dot, theta, theta_dot]`.
#[derive(Debug, Clone)]
pub struct RawToObservation {
    pub sensors: Sensors,
    pub calibration: Calibration,
    memory: SensorMemory,
    primed: bool,
}

impl RawToObservation {
    /// Needs a model with encoder and ADC quantization on: those give the
    /// counts-per-metre and volts-per-code the raw readings are in.
    pub fn new(model: &Model, calibration: Calibration) -> Result<Self> {
        let s = model.sensors;
        let positive = |v: f64| v > 0.0; // false for NaN too
        if !positive(s.encoder_m_per_count) || !positive(s.adc_lsb_v) {
            return Err(Error::Unsupported(
                "the rig profile must have encoder_quantization and adc_quantization on: \
                 they give the scale of the raw encoder counts and ADC codes"
                    .into(),
            ));
        }
        Ok(RawToObservation { sensors: s, calibration, memory: SensorMemory::default(), primed: false })
    }

    /// Position and angle of one raw reading, calibrated.
    pub fn position_angle(&self, encoder_counts: i64, adc_code: i64) -> (f64, f64) {
        let x = self.sensors.counts_to_position(encoder_counts - self.calibration.encoder_zero_counts);
        let raw_th = self.sensors.adc_code_to_angle(adc_code);
        let th = if self.calibration.angle_offset_rad == 0.0 {
            raw_th
        } else {
            wrap_angle(raw_th - self.calibration.angle_offset_rad)
        };
        (x, th)
    }

    /// Forgets the derivative memory: the next reading primes it (velocities 0).
    pub fn restart(&mut self) {
        self.primed = false;
    }

    /// Converts the reading of a sample `periods` after the previous one
    /// (1 normally; more after lost frames, so velocities stay per second).
    pub fn observe(&mut self, encoder_counts: i64, adc_code: i64, periods: u32) -> Observation {
        let (x, th) = self.position_angle(encoder_counts, adc_code);
        if !self.primed {
            self.primed = true;
            return self.sensors.prime_from(&mut self.memory, x, th);
        }
        if periods <= 1 {
            self.sensors.derive(&mut self.memory, x, th)
        } else {
            let mut s = self.sensors;
            s.period_s *= periods as f64;
            s.derive(&mut self.memory, x, th)
        }
    }
}

/// The amplifier set-point code: a signed 16-bit DAC over +-limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmpCoding {
    /// Command units (A or V) per code.
    pub units_per_code: f64,
    /// Amplifier limit in command units, enforced by the host.
    pub limit: f64,
}

/// Full-scale code of the 16-bit set-point.
pub const FULL_SCALE_CODE: i32 = 32767;

impl AmpCoding {
    pub fn from_model(model: &Model) -> Result<Self> {
        let limit = model.amp.limit;
        if !limit.is_finite() || limit <= 0.0 {
            return Err(Error::Unsupported("the rig profile must have saturation on: the amplifier limit sets the set-point scale".into()));
        }
        Ok(AmpCoding { units_per_code: limit / FULL_SCALE_CODE as f64, limit })
    }

    /// Clamps a command to the amplifier limit and codes it; returns the code
    /// and the command it stands for (what the amplifier will really get).
    pub fn encode(&self, command: f64) -> (i32, f64) {
        let c = command.clamp(-self.limit, self.limit);
        let code = ((c / self.units_per_code).round() as i64).clamp(-(FULL_SCALE_CODE as i64), FULL_SCALE_CODE as i64) as i32;
        (code, self.decode(code))
    }

    pub fn decode(&self, code: i32) -> f64 {
        code as f64 * self.units_per_code
    }
}
