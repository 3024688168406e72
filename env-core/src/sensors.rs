//! What the rig measures: encoder, potentiometer through the ADC, derivatives.
//!
//! The default observation is this, not the true state: position in encoder
//! pulses, velocity from pulse differences over one period (0.0654 m/s per
//! pulse), angle through the potentiometer and a 16-bit ADC, and theta_dot
//! from the filtered discrete derivative of report section 5.2.

use std::f64::consts::PI;

use rand_distr::{Distribution, StandardNormal};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::dynamics::State;
use crate::effects::kinds::*;
use crate::profile::Profile;

/// A measured observation `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`.
pub type Observation = [f64; 4];

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensors {
    /// Metres per encoder pulse; 0 without `encoder_quantization`.
    pub encoder_m_per_count: f64,
    /// ADC step in volts; 0 without `adc_quantization`.
    pub adc_lsb_v: f64,
    /// ADC clipping range +-V (infinite without `adc_quantization`).
    pub adc_range_v: f64,
    pub pot_rad_per_v: f64,
    pub noise_x_m: f64,
    pub noise_theta_rad: f64,
    pub angle_offset_rad: f64,
    /// Filter time constant of the theta derivative; 0 means plain difference.
    pub derivative_time_constant_s: f64,
    pub measurement_delay_samples: usize,
    pub period_s: f64,
}

/// What the sensor chain remembers between samples.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorMemory {
    pub prev_x_m: f64,
    pub prev_theta_rad: f64,
    pub theta_dot_filtered: f64,
}

impl Sensors {
    pub fn from_profile(p: &Profile) -> Self {
        let adc = p.params::<AdcQuantization>();
        let noise = p.params::<SensorNoise>();
        Sensors {
            encoder_m_per_count: p.params::<EncoderQuantization>().encoder_m_per_count,
            // neutral: infinite bits and range, so a zero step and no clipping
            adc_lsb_v: if adc.adc_bits.is_finite() { 2.0 * adc.adc_range_v / 2f64.powf(adc.adc_bits) } else { 0.0 },
            adc_range_v: adc.adc_range_v,
            pot_rad_per_v: p.rig_constants().pot_rad_per_v,
            noise_x_m: noise.noise_x_m,
            noise_theta_rad: noise.noise_theta_rad,
            angle_offset_rad: p.params::<AngleOffset>().angle_offset_rad,
            derivative_time_constant_s: p.params::<DerivativeFilter>().derivative_time_constant_s,
            measurement_delay_samples: p.params::<Delay>().measurement_delay_samples as usize,
            period_s: p.rig_constants().control_period_s,
        }
    }

    /// Encoder reading of the cart position.
    #[inline]
    pub fn read_position(&self, x_m: f64, rng: &mut Xoshiro256PlusPlus) -> f64 {
        let x = x_m + gaussian(self.noise_x_m, rng);
        if self.encoder_m_per_count > 0.0 {
            round_half_away(x / self.encoder_m_per_count) * self.encoder_m_per_count
        } else {
            x
        }
    }

    /// Potentiometer reading of the angle, wrapped to (-pi, pi] as the
    /// potentiometer's 20 V span covers one turn.
    #[inline(always)]
    pub fn read_angle(&self, theta_rad: f64, rng: &mut Xoshiro256PlusPlus) -> f64 {
        let th = wrap_angle(theta_rad + self.angle_offset_rad + gaussian(self.noise_theta_rad, rng));
        let mut volts = (th / self.pot_rad_per_v).clamp(-self.adc_range_v, self.adc_range_v);
        if self.adc_lsb_v > 0.0 {
            volts = round_half_away(volts / self.adc_lsb_v) * self.adc_lsb_v;
        }
        volts * self.pot_rad_per_v
    }

    /// Takes the first reading after a reset: velocities read zero.
    pub fn prime(&self, mem: &mut SensorMemory, s: &State, rng: &mut Xoshiro256PlusPlus) -> Observation {
        let x = self.read_position(s.x_m, rng);
        let th = self.read_angle(s.theta_rad, rng);
        self.prime_from(mem, x, th)
    }

    /// Takes one periodic reading.
    #[inline(always)]
    pub fn measure(&self, mem: &mut SensorMemory, s: &State, rng: &mut Xoshiro256PlusPlus) -> Observation {
        let x = self.read_position(s.x_m, rng);
        let th = self.read_angle(s.theta_rad, rng);
        self.derive(mem, x, th)
    }

    /// The derivative half of [`Sensors::measure`]: from one position and
    /// angle reading to the full observation. Shared with the real-rig
    /// adapter so that hardware readings become observations exactly as the
    /// simulator's do.
    #[inline]
    pub fn derive(&self, mem: &mut SensorMemory, x: f64, th: f64) -> Observation {
        let x_dot = (x - mem.prev_x_m) / self.period_s;
        // Unwrap across the potentiometer's +-pi seam so the derivative does not spike.
        let d_th = wrap_angle(th - mem.prev_theta_rad);
        let t = self.derivative_time_constant_s;
        // Backward-Euler discretization of s/(T s + 1): y = (T y_prev + d_theta)/(T + Ts).
        let th_dot = (t * mem.theta_dot_filtered + d_th) / (t + self.period_s);
        *mem = SensorMemory { prev_x_m: x, prev_theta_rad: th, theta_dot_filtered: th_dot };
        [x, x_dot, th, th_dot]
    }

    /// The first reading after a reset from a position and angle reading
    /// (velocities read zero), as [`Sensors::prime`] does.
    pub fn prime_from(&self, mem: &mut SensorMemory, x: f64, th: f64) -> Observation {
        *mem = SensorMemory { prev_x_m: x, prev_theta_rad: th, theta_dot_filtered: 0.0 };
        [x, 0.0, th, 0.0]
    }

    /// Encoder count of a quantized position reading (needs `encoder_quantization`).
    #[inline]
    pub fn position_to_counts(&self, x_m: f64) -> i64 {
        (x_m / self.encoder_m_per_count).round() as i64
    }

    /// Position of an encoder count, bit-for-bit what [`Sensors::read_position`] returns.
    #[inline]
    pub fn counts_to_position(&self, counts: i64) -> f64 {
        counts as f64 * self.encoder_m_per_count
    }

    /// ADC code of a quantized angle reading (needs `adc_quantization`).
    #[inline]
    pub fn angle_to_adc_code(&self, theta_rad: f64) -> i64 {
        (theta_rad / (self.adc_lsb_v * self.pot_rad_per_v)).round() as i64
    }

    /// Angle of an ADC code, bit-for-bit what [`Sensors::read_angle`] returns.
    #[inline]
    pub fn adc_code_to_angle(&self, code: i64) -> f64 {
        code as f64 * self.adc_lsb_v * self.pot_rad_per_v
    }
}

/// Zero-mean normal sample, drawing nothing from `rng` when `sigma` is 0.
#[inline]
fn gaussian(sigma: f64, rng: &mut Xoshiro256PlusPlus) -> f64 {
    if sigma > 0.0 {
        let z: f64 = StandardNormal.sample(rng);
        sigma * z
    } else {
        0.0
    }
}

/// Wraps an angle to (-pi, pi].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    if a > -PI && a <= PI {
        return a;
    }
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI { PI } else { w }
}

/// `v.round()` (half away from zero), bit for bit, without the library
/// call: the baseline x86-64 target has no rounding instruction, so
/// `f64::round` is a software routine, two calls a period for the
/// quantized sensors. Adds the largest double below one half (towards `v`'s
/// sign) and truncates through an integer, exact below 2^52, where every
/// larger value is whole already; keeps the sign of a zero. No branch on the
/// fraction: the sensor noise makes it unpredictable.
#[inline(always)]
pub(crate) fn round_half_away(v: f64) -> f64 {
    const WHOLE_FROM: f64 = 4_503_599_627_370_496.0; // 2^52
    const BELOW_HALF: f64 = 0.499_999_999_999_999_94;
    if !(v.abs() < WHOLE_FROM) {
        return v; // whole, infinite or NaN
    }
    (((v + BELOW_HALF.copysign(v)) as i64) as f64).copysign(v)
}

#[cfg(test)]
mod tests {
    use super::round_half_away;

    #[test]
    fn round_half_away_is_the_library_round_bit_for_bit() {
        let mut values = vec![0.0, -0.0, 0.5, -0.5, 1.5, -1.5, 2.5, -2.5, 0.49999999999999994, -0.49999999999999994, 0.3, -0.3, 0.7, -0.7];
        values.extend([4_503_599_627_370_495.5, -4_503_599_627_370_495.5, 4_503_599_627_370_496.0, 1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY, f64::MIN_POSITIVE, -f64::MIN_POSITIVE]);
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        for _ in 0..200_000 {
            // xorshift over bit patterns, scaled to the sensors' counts and beyond
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let unit = (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            values.push(unit * [1.0, 10.0, 7e4, 1e9, 1e17][(x % 5) as usize]);
        }
        for v in values {
            assert_eq!(round_half_away(v).to_bits(), v.round().to_bits(), "{v:e}");
        }
        assert!(round_half_away(f64::NAN).is_nan());
    }
}
