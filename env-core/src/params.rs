//! Named numeric parameters with units and allowed ranges.
//!
//! A [`ParamSpec`] is the single description of a number in a rig profile: its
//! key (with the unit in the name), its default (the report's value), and the
//! range a profile may set it to. Loading, validation, domain randomization and
//! the identification workflow all go through these specs, so a range lives in
//! exactly one place.

use crate::error::ConfigError;

/// One numeric parameter of the rig or of an effect.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    /// Key in the profile file; the unit is part of the name (`_kg`, `_n`, `_a`).
    pub key: &'static str,
    /// Unit, for messages and documentation.
    pub unit: &'static str,
    /// Default value: the report's number where it gives one.
    pub default: f64,
    /// Smallest allowed value (inclusive).
    pub min: f64,
    /// Largest allowed value (inclusive).
    pub max: f64,
    /// Whether the value must be a whole number (sample counts, bits).
    pub integer: bool,
    /// Where the value comes from / what it means.
    pub doc: &'static str,
}

impl ParamSpec {
    /// Checks `value` against the range, naming `field` in the error.
    pub fn check(&self, field: &str, value: f64) -> Result<f64, ConfigError> {
        let range = format!("[{}, {}] {}", self.min, self.max, self.unit);
        if !value.is_finite() || value < self.min || value > self.max {
            return Err(ConfigError::new(field, format!("must be in {range}, got {value}")));
        }
        if self.integer && value.fract() != 0.0 {
            return Err(ConfigError::new(
                field,
                format!("must be a whole number in {range}, got {value}"),
            ));
        }
        Ok(value)
    }
}

/// Shorthand for declaring a real-valued spec in a `const` table.
pub const fn real(
    key: &'static str,
    unit: &'static str,
    default: f64,
    min: f64,
    max: f64,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec { key, unit, default, min, max, integer: false, doc }
}

/// Shorthand for declaring a whole-number spec in a `const` table.
pub const fn whole(
    key: &'static str,
    unit: &'static str,
    default: f64,
    min: f64,
    max: f64,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec { key, unit, default, min, max, integer: true, doc }
}

macro_rules! rig_params {
    ($( $key:ident : $kind:ident($unit:literal, $default:expr, $min:expr, $max:expr, $doc:literal) ),+ $(,)?) => {
        /// Physical constants of the rig that are not an optional effect.
        ///
        /// Values from report Table 4, Table 9 and Appendix I (see
        /// `shared/reference/thesis-numbers.md`).
        pub const RIG_PARAMS: &[ParamSpec] = &[$( $kind(stringify!($key), $unit, $default, $min, $max, $doc) ),+];

        /// The rig constants as typed fields (units in the names), for code:
        /// [`crate::Profile::rig_constants`]. A misspelled constant does not
        /// compile, where a string key would panic when it is first read.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct RigConstants { $( #[doc = $doc] pub $key: f64 ),+ }

        impl RigConstants {
            /// From a profile's values, in [`RIG_PARAMS`] order.
            pub fn from_values(values: &[f64]) -> RigConstants {
                let mut v = values.iter().copied();
                RigConstants { $( $key: v.next().unwrap_or($default) ),+ }
            }
        }
    };
}

rig_params! {
    cart_mass_kg: real("kg", 1.3032, 1e-3, 100.0, "cart mass M (report 3.5.1)"),
    pendulum_mass_kg: real("kg", 0.277, 0.0, 100.0, "pendulum mass m; 0 models the cart alone"),
    pendulum_length_m: real("m", 0.868, 1e-3, 10.0, "full pendulum length L; l = L/2"),
    gravity_m_s2: real("m/s^2", 9.80655, 0.0, 100.0, "g as in Appendix I"),
    torque_constant_n_m_per_a: real("N m/A", 0.0592, 1e-6, 10.0, "k_T (Table 1)"),
    armature_resistance_ohm: real("ohm", 1.1, 1e-3, 1000.0, "R (Table 1)"),
    pulley_radius_m: real("m", 0.026, 1e-4, 1.0, "r_m (Appendix IIIc)"),
    gear_ratio: real("-", 1.0, 1e-3, 1000.0, "k_g; no gearbox"),
    rail_half_length_m: real("m", 0.77, 0.01, 100.0, "(1.67 m rail - 0.13 m cart)/2: hard stops"),
    pot_rad_per_v: real("rad/V", 0.314, 1e-4, 10.0, "potentiometer gain, 2 pi over 20 V (Appendix IIIb)"),
    control_period_s: real("s", 0.005, 1e-4, 1.0, "Ts: 200 Hz zero-order hold (3.5.2)"),
    substeps: whole("-", 5.0, 1.0, 1000.0, "RK4 substeps per control period"),
}

/// Looks up a spec by key in a table.
pub fn find<'a>(table: &'a [ParamSpec], key: &str) -> Option<(usize, &'a ParamSpec)> {
    table.iter().enumerate().find(|(_, s)| s.key == key)
}
