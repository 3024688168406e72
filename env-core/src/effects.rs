//! The effect catalog: every non-ideal effect of the rig, by name.
//!
//! This table is the spine of the project. Profiles switch effects on and off
//! by these names, ablations remove them one at a time, and the identification
//! workflow adds them one at a time. An entry holds the effect's name, the
//! stage of the model it acts in, a one-line summary and its parameters. The
//! compiled [`crate::model::Model`] reads each effect's parameters through
//! [`EffectId`] and turns an absent effect into its neutral value (zero
//! friction, infinite limit, no delay), so no other code checks switches.

use crate::params::{real, whole, ParamSpec};

/// Where in the signal chain an effect acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Between the command and the motor force (amplifier, motor).
    Actuator,
    /// Forces of the rail and pivot on the rigid bodies.
    Friction,
    /// Changes to the rigid-body equations themselves.
    Dynamics,
    /// Position limits.
    Limits,
    /// Between the true state and the observation.
    Sensor,
}

/// One entry of the catalog.
#[derive(Debug, Clone, Copy)]
pub struct EffectSpec {
    pub name: &'static str,
    pub stage: Stage,
    pub summary: &'static str,
    pub params: &'static [ParamSpec],
}

macro_rules! catalog {
    ($( $id:ident = $name:literal, $stage:ident, $summary:literal, [ $($p:expr),* $(,)? ] ;)*) => {
        /// Identifier of a catalog entry; `EffectId as usize` indexes [`CATALOG`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum EffectId { $($id),* }

        /// All effects, in a fixed order (the order of [`EffectId`]).
        pub const CATALOG: &[EffectSpec] = &[
            $( EffectSpec { name: $name, stage: Stage::$stage, summary: $summary, params: &[$($p),*] } ),*
        ];

        impl EffectId {
            /// Every id, in catalog order.
            pub const ALL: &'static [EffectId] = &[$(EffectId::$id),*];
        }
    };
}

catalog! {
    Viscous = "viscous", Friction,
        "rail viscous friction (eq. 47) plus motor bearing damping B_m/r_m^2",
        [real("rail_viscous_n_s_per_m", "N s/m", 5.1343, 0.0, 1000.0, "eps, eq. 47"),
         real("bearing_damping_n_m_s_per_rad", "N m s/rad", 7.64e-5, 0.0, 1.0, "B_m, Appendix Ib")];
    Coulomb = "coulomb", Friction,
        "rail Coulomb friction while sliding, opposing velocity",
        [real("coulomb_n", "N", 11.206, 0.0, 1000.0, "mu_c F_N, eq. 47")];
    Stiction = "stiction", Friction,
        "static friction: the cart sticks until the net force exceeds breakaway",
        [real("breakaway_n", "N", 12.108, 0.0, 1000.0, "mu_s F_N, eq. 47; must be >= coulomb_n")];
    Stribeck = "stribeck", Friction,
        "friction falls from breakaway to Coulomb as speed rises (exp(-(v/v_s)^2))",
        [real("stribeck_velocity_m_s", "m/s", 0.02, 1e-5, 10.0, "Stribeck speed v_s")];
    PivotDamping = "pivot_damping", Friction,
        "viscous torque at the pendulum pivot (report: B = 0)",
        [real("pivot_damping_n_m_s_per_rad", "N m s/rad", 5e-4, 0.0, 10.0, "pivot damping B")];
    DeadZone = "dead_zone", Actuator,
        "no motor force for commands inside +-dead zone (report 4.2.2)",
        [real("dead_zone_current_a", "A", 2.51, 0.0, 100.0, "current mode, Table 2 / eq. 20"),
         real("dead_zone_voltage_v", "V", 0.87, 0.0, 100.0, "voltage mode, 4.2.2")];
    Saturation = "saturation", Actuator,
        "amplifier output limits (KEPCO BOP 36-12M)",
        [real("max_current_a", "A", 12.0, 1e-3, 1000.0, "current mode limit"),
         real("max_voltage_v", "V", 36.0, 1e-3, 1000.0, "voltage mode limit")];
    Delay = "delay", Actuator,
        "whole-sample delays of the command and of the measurements",
        [whole("command_delay_samples", "samples", 1.0, 0.0, 8.0, "command applied this many periods late"),
         whole("measurement_delay_samples", "samples", 0.0, 0.0, 8.0, "observation this many periods old")];
    AmpLag = "amp_lag", Actuator,
        "first-order lag of the amplifier output",
        [real("amp_time_constant_s", "s", 1e-3, 1e-6, 1.0, "amplifier time constant")];
    MotorInertia = "motor_inertia", Dynamics,
        "rotor and pulley inertia carried by the cart, gamma = J/r_m^2 (eq. 37)",
        [real("rotor_inertia_kg_m2", "kg m^2", 3.5e-5, 0.0, 1.0, "J, Table 1")];
    BackEmf = "back_emf", Actuator,
        "back-EMF in voltage mode: F = alpha V - beta x_dot (eq. A6); no effect in current mode",
        [real("back_emf_v_s_per_rad", "V s/rad", 0.0592, 0.0, 10.0, "k_e, Table 1")];
    SoftLimit = "soft_limit", Limits,
        "the rig's switch cuts the motor input while |x| >= soft limit (2.4.1)",
        [real("soft_limit_m", "m", 0.5, 0.0, 100.0, "soft limit")];
    EncoderQuantization = "encoder_quantization", Sensor,
        "cart position in whole encoder pulses; velocity from count differences over Ts",
        [real("encoder_m_per_count", "m", 0.000327, 1e-9, 1.0, "2 pi r_m / 500 (Appendix IIIa)")];
    AdcQuantization = "adc_quantization", Sensor,
        "potentiometer voltage through a clipped, quantized ADC",
        [whole("adc_bits", "bits", 16.0, 1.0, 32.0, "ADC resolution"),
         real("adc_range_v", "V", 10.0, 1e-3, 1000.0, "ADC input range +-")];
    SensorNoise = "sensor_noise", Sensor,
        "white Gaussian noise on the position and angle readings",
        [real("noise_x_m", "m", 0.0, 0.0, 1.0, "position noise sigma"),
         real("noise_theta_rad", "rad", 5e-4, 0.0, 1.0, "angle noise sigma")];
    AngleOffset = "angle_offset", Sensor,
        "constant error of the measured angle (potentiometer calibration)",
        [real("angle_offset_rad", "rad", 0.0072, -1.0, 1.0, "0.023 V x 0.314 rad/V uncorrected")];
    DerivativeFilter = "derivative_filter", Sensor,
        "theta_dot by the first-order filtered discrete derivative (5.2); off: plain difference",
        [real("derivative_time_constant_s", "s", 0.01, 1e-6, 10.0, "filter time constant T")];
}

impl EffectId {
    /// The catalog entry of this effect.
    pub fn spec(self) -> &'static EffectSpec {
        &CATALOG[self as usize]
    }

    /// The catalog name (`"coulomb"`).
    pub fn name(self) -> &'static str {
        self.spec().name
    }

    /// Looks an effect up by its catalog name.
    pub fn from_name(name: &str) -> Option<EffectId> {
        EffectId::ALL.iter().copied().find(|e| e.name() == name)
    }
}

/// The catalog names, in order: what `cartpend effects` and the Python
/// `cartpend.effects()` list.
pub fn effect_names() -> Vec<&'static str> {
    CATALOG.iter().map(|e| e.name).collect()
}
