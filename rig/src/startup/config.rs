//! The start-up's configuration: how it homes, its time limits, its pushes
//! and its tolerances.

use crate::error::Error;

/// How start-up finds the encoder count at the track centre.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Homing {
    /// Drive to both soft-limit switches; the zero is their midpoint.
    Switches,
    /// Take `StartupConfig::encoder_zero_counts` as it is (a zero found
    /// earlier, or a cart that stood at the centre mark at power-up).
    Configured,
}

impl std::str::FromStr for Homing {
    type Err = Error;
    fn from_str(s: &str) -> crate::error::Result<Self> {
        match s {
            "switches" => Ok(Homing::Switches),
            "configured" => Ok(Homing::Configured),
            _ => Err(Error::config("homing", format!("must be \"switches\" or \"configured\", got {s:?}"))),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct StartupConfig {
    /// Seconds each stage may take before start-up fails, by stage.
    pub timeout_check_s: f64,
    pub timeout_signs_s: f64,
    /// Per homing direction; it includes waiting for a person to push the
    /// cart back from beyond a switch that cut the motor.
    pub timeout_home_s: f64,
    pub timeout_centre_s: f64,
    pub timeout_rest_s: f64,
    pub timeout_in_range_s: f64,
    /// Current of the sign pulses and of centring, A: above the rail's
    /// breakaway (2.51 A on the report's rig), well below the limit. Under
    /// current drive it is the command.
    pub probe_current_a: f64,
    /// The same push under voltage drive, V: the command is in volts there,
    /// and 3 "A" sent as 3 V is another push altogether (at standstill a
    /// voltage V drives V / R amperes). `None`: voltage start-up is refused.
    pub probe_voltage_v: Option<f64>,
    /// Length of each sign pulse, s.
    pub probe_s: f64,
    pub centre_tolerance_m: f64,
    pub homing: Homing,
    /// Speed of homing and centring, m/s: a switch edge is found to within
    /// one period of travel.
    pub slow_speed_m_s: f64,
    /// The distance between the switch edges may differ from the model's
    /// `2 * soft_limit_m` by this much, m.
    pub home_span_tolerance_m: f64,
    /// At rest: the angle stays within this band and the cart stands
    /// (|x_dot| below `rest_x_dot_m_s`) for `rest_hold_periods` periods
    /// of the hanging pendulum's swing.
    pub rest_band_rad: f64,
    pub rest_x_dot_m_s: f64,
    pub rest_hold_periods: u32,
    /// At rest: the mean angles over the first and the last swing period
    /// of the hold differ by at most this, rad (a swing averages out over
    /// whole periods; a creep towards the rest angle does not).
    pub rest_drift_rad: f64,
    /// The re-zero averages over this many whole swing periods, so that a
    /// swing left within the rest band averages out.
    pub rezero_periods: u32,
    /// Balancing: |theta| within this for `in_range_hold_s` (None: skip the stage).
    pub in_range_rad: Option<f64>,
    pub in_range_hold_s: f64,
    /// The encoder count at the track centre with `Homing::Configured`.
    pub encoder_zero_counts: i64,
    /// The potentiometer offset to start from, rad (the re-zero refines it).
    pub angle_offset_rad: f64,
    /// A reset between episodes, with the rig already checked and
    /// calibrated: skip the sign pulses and the re-zero, keep
    /// `angle_offset_rad`, centre the cart, then wait in range (balancing)
    /// or at rest (swing-up).
    pub quick: bool,
}

impl Default for StartupConfig {
    fn default() -> Self {
        StartupConfig {
            timeout_check_s: 1.0,
            timeout_signs_s: 2.0,
            timeout_home_s: 120.0,
            timeout_centre_s: 60.0,
            timeout_rest_s: 60.0,
            timeout_in_range_s: 120.0,
            probe_current_a: 3.0,
            probe_voltage_v: None,
            probe_s: 0.15,
            centre_tolerance_m: 0.01,
            homing: Homing::Switches,
            slow_speed_m_s: 0.1,
            home_span_tolerance_m: 0.01,
            rest_band_rad: 0.01,
            rest_x_dot_m_s: 1e-9,
            rest_hold_periods: 2,
            rest_drift_rad: 5e-4,
            rezero_periods: 2,
            in_range_rad: Some(0.1),
            in_range_hold_s: 0.2,
            encoder_zero_counts: 0,
            angle_offset_rad: 0.0,
            quick: false,
        }
    }
}
