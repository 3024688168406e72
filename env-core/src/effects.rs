//! The effect catalog: every non-ideal effect of the rig, by name.
//!
//! This table is the spine of the project. Profiles switch effects on and off
//! by these names, ablations remove them one at a time, and the identification
//! workflow adds them one at a time. An entry holds the effect's name, the
//! stage of the model it acts in, a one-line summary, its parameters (unit,
//! default, range, doc and the neutral value that makes it absent), how
//! `sysid` searches it and which effects it can be confused with. The macro
//! emits a typed parameter struct per effect: stage code reads
//! `profile.params::<kinds::Coulomb>()`, which gives the neutral values while
//! the effect is off, so stages do not check switches and a wrong parameter
//! name does not compile. Adding an effect: `docs/adding-an-effect.md`.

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
    /// How `sysid` searches the effect's main parameter when the effect is
    /// missing from a profile (`None`: not identified from a log, e.g. the
    /// sensor resolutions, which come from data sheets).
    pub search: Option<Search>,
    /// Effects one log may not tell apart from this one: `sysid` searches
    /// them jointly and reports when the data cannot separate them.
    pub lookalikes: &'static [EffectId],
}

/// A search range of an effect's main parameter, in its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Search {
    pub low: f64,
    pub high: f64,
    pub scale: SearchScale,
}

/// How a search range is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchScale {
    Linear,
    /// Evenly in log: for time constants and speeds spanning decades.
    Log,
    /// Whole numbers (sample counts).
    Integer,
}

/// A catalog effect as a type: `profile.params::<Coulomb>()` reads its
/// typed parameters, so a wrong parameter name does not compile.
pub trait Effect {
    const ID: EffectId;
    /// The effect's parameter struct (one `f64` field per parameter, named
    /// with its unit).
    type Params: Copy + std::fmt::Debug;
    /// The values that make the effect absent (zero friction, an infinite
    /// limit, no delay): what a stage sees while the effect is off.
    const NEUTRAL: Self::Params;
    /// The struct from the profile's values, in catalog order.
    fn from_values(values: &[f64]) -> Self::Params;
}

const fn search(low: f64, high: f64, scale: SearchScale) -> Option<Search> {
    Some(Search { low, high, scale })
}

macro_rules! catalog {
    ($(
        $id:ident = $name:literal, $stage:ident, $summary:literal,
        $params:ident { $( $key:ident : $kind:ident($unit:literal, $default:expr, $min:expr, $max:expr, $pdoc:literal) neutral $neutral:expr ),+ $(,)? },
        search $search:expr, lookalikes [ $($look:ident),* ];
    )*) => {
        /// Identifier of a catalog entry; `EffectId as usize` indexes [`CATALOG`].
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum EffectId { $($id),* }

        /// All effects, in a fixed order (the order of [`EffectId`]).
        pub const CATALOG: &[EffectSpec] = &[
            $( EffectSpec {
                name: $name,
                stage: Stage::$stage,
                summary: $summary,
                params: &[$( $kind(stringify!($key), $unit, $default, $min, $max, $pdoc) ),+],
                search: $search,
                lookalikes: &[$(EffectId::$look),*],
            } ),*
        ];

        impl EffectId {
            /// Every id, in catalog order.
            pub const ALL: &'static [EffectId] = &[$(EffectId::$id),*];
        }

        $(
            #[doc = concat!("Parameters of the `", $name, "` effect: ", $summary, ".")]
            #[derive(Debug, Clone, Copy, PartialEq)]
            pub struct $params { $( #[doc = $pdoc] pub $key: f64 ),+ }
        )*

        /// The catalog's effects as types, for [`crate::Profile::params`].
        pub mod kinds {
            use super::*;
            $(
                #[doc = concat!("The `", $name, "` effect: ", $summary, ".")]
                pub struct $id;

                impl Effect for $id {
                    const ID: EffectId = EffectId::$id;
                    type Params = $params;
                    const NEUTRAL: $params = $params { $( $key: $neutral ),+ };
                    fn from_values(values: &[f64]) -> $params {
                        let mut v = values.iter().copied();
                        // A profile holds one value per catalog parameter (checked when it is built).
                        $params { $( $key: v.next().unwrap_or($neutral) ),+ }
                    }
                }
            )*
        }
    };
}

const INF: f64 = f64::INFINITY;

catalog! {
    Viscous = "viscous", Friction,
        "rail viscous friction (eq. 47) plus motor bearing damping B_m/r_m^2",
        ViscousParams {
            rail_viscous_n_s_per_m: real("N s/m", 5.1343, 0.0, 1000.0, "eps, eq. 47") neutral 0.0,
            bearing_damping_n_m_s_per_rad: real("N m s/rad", 7.64e-5, 0.0, 1.0, "B_m, Appendix Ib") neutral 0.0,
        },
        search search(0.0, 30.0, SearchScale::Linear), lookalikes [BackEmf];
    Coulomb = "coulomb", Friction,
        "rail Coulomb friction while sliding, opposing velocity",
        CoulombParams { coulomb_n: real("N", 11.206, 0.0, 1000.0, "mu_c F_N, eq. 47") neutral 0.0 },
        search search(0.0, 30.0, SearchScale::Linear), lookalikes [DeadZone];
    Stiction = "stiction", Friction,
        "static friction: the cart sticks until the net force exceeds breakaway",
        StictionParams { breakaway_n: real("N", 12.108, 0.0, 1000.0, "mu_s F_N, eq. 47; must be >= coulomb_n") neutral 0.0 },
        search search(0.0, 10.0, SearchScale::Linear), lookalikes [DeadZone];
    Stribeck = "stribeck", Friction,
        "friction falls from breakaway to Coulomb as speed rises (exp(-(v/v_s)^2))",
        StribeckParams { stribeck_velocity_m_s: real("m/s", 0.02, 1e-5, 10.0, "Stribeck speed v_s") neutral 0.0 },
        search search(1e-3, 0.5, SearchScale::Log), lookalikes [];
    PivotDamping = "pivot_damping", Friction,
        "viscous torque at the pendulum pivot (report: B = 0)",
        PivotDampingParams { pivot_damping_n_m_s_per_rad: real("N m s/rad", 5e-4, 0.0, 10.0, "pivot damping B") neutral 0.0 },
        search search(0.0, 0.05, SearchScale::Linear), lookalikes [PivotCoulomb];
    PivotCoulomb = "pivot_coulomb", Friction,
        "dry friction torque at the pendulum pivot (bearing), smoothed over a small angular speed",
        PivotCoulombParams {
            pivot_coulomb_n_m: real("N m", 1e-3, 0.0, 1.0, "dry friction torque of the pivot bearing") neutral 0.0,
            pivot_coulomb_speed_rad_s: real("rad/s", 0.01, 1e-6, 10.0, "speed over which the torque reaches its level (tanh)") neutral 0.01,
        },
        search search(0.0, 0.02, SearchScale::Linear), lookalikes [PivotDamping];
    DeadZone = "dead_zone", Actuator,
        "no motor force for commands inside +-dead zone (report 4.2.2)",
        DeadZoneParams {
            dead_zone_current_a: real("A", 2.51, 0.0, 100.0, "current mode, Table 2 / eq. 20") neutral 0.0,
            dead_zone_voltage_v: real("V", 0.87, 0.0, 100.0, "voltage mode, 4.2.2") neutral 0.0,
        },
        search search(0.0, 5.0, SearchScale::Linear), lookalikes [Coulomb, Stiction];
    Saturation = "saturation", Actuator,
        "amplifier output limits (KEPCO BOP 36-12M)",
        SaturationParams {
            max_current_a: real("A", 12.0, 1e-3, 1000.0, "current mode limit") neutral INF,
            max_voltage_v: real("V", 36.0, 1e-3, 1000.0, "voltage mode limit") neutral INF,
        },
        search search(0.0, INF, SearchScale::Linear), lookalikes [];
    Delay = "delay", Actuator,
        "whole-sample delays of the command and of the measurements",
        DelayParams {
            command_delay_samples: whole("samples", 1.0, 0.0, 8.0, "command applied this many periods late") neutral 0.0,
            measurement_delay_samples: whole("samples", 0.0, 0.0, 8.0, "observation this many periods old") neutral 0.0,
        },
        search search(0.0, 8.0, SearchScale::Integer), lookalikes [AmpLag];
    AmpLag = "amp_lag", Actuator,
        "first-order lag of the amplifier output",
        AmpLagParams { amp_time_constant_s: real("s", 1e-3, 1e-6, 1.0, "amplifier time constant") neutral 0.0 },
        search search(1e-4, 0.1, SearchScale::Log), lookalikes [Delay];
    MotorInertia = "motor_inertia", Dynamics,
        "rotor and pulley inertia carried by the cart, gamma = J/r_m^2 (eq. 37)",
        MotorInertiaParams { rotor_inertia_kg_m2: real("kg m^2", 3.5e-5, 0.0, 1.0, "J, Table 1") neutral 0.0 },
        search search(1e-6, 1e-3, SearchScale::Log), lookalikes [];
    BackEmf = "back_emf", Actuator,
        "back-EMF in voltage mode: F = alpha V - beta x_dot (eq. A6); no effect in current mode",
        BackEmfParams { back_emf_v_s_per_rad: real("V s/rad", 0.0592, 0.0, 10.0, "k_e, Table 1") neutral 0.0 },
        search search(0.0, 0.3, SearchScale::Linear), lookalikes [Viscous];
    SoftLimit = "soft_limit", Limits,
        "the rig's switch cuts the motor input while |x| >= soft limit (2.4.1)",
        SoftLimitParams { soft_limit_m: real("m", 0.5, 0.0, 100.0, "soft limit") neutral INF },
        search None, lookalikes [];
    EncoderQuantization = "encoder_quantization", Sensor,
        "cart position in whole encoder pulses; velocity from count differences over Ts",
        EncoderQuantizationParams { encoder_m_per_count: real("m", 0.000327, 1e-9, 1.0, "2 pi r_m / 500 (Appendix IIIa)") neutral 0.0 },
        search None, lookalikes [];
    AdcQuantization = "adc_quantization", Sensor,
        "potentiometer voltage through a clipped, quantized ADC",
        AdcQuantizationParams {
            adc_bits: whole("bits", 16.0, 1.0, 32.0, "ADC resolution") neutral INF,
            adc_range_v: real("V", 10.0, 1e-3, 1000.0, "ADC input range +-") neutral INF,
        },
        search None, lookalikes [];
    SensorNoise = "sensor_noise", Sensor,
        "white Gaussian noise on the position and angle readings",
        SensorNoiseParams {
            noise_x_m: real("m", 0.0, 0.0, 1.0, "position noise sigma") neutral 0.0,
            noise_theta_rad: real("rad", 5e-4, 0.0, 1.0, "angle noise sigma") neutral 0.0,
        },
        search None, lookalikes [];
    AngleOffset = "angle_offset", Sensor,
        "constant error of the measured angle (potentiometer calibration)",
        AngleOffsetParams { angle_offset_rad: real("rad", 0.0072, -1.0, 1.0, "0.023 V x 0.314 rad/V uncorrected") neutral 0.0 },
        search search(-0.2, 0.2, SearchScale::Linear), lookalikes [];
    DerivativeFilter = "derivative_filter", Sensor,
        "theta_dot by the first-order filtered discrete derivative (5.2); off: plain difference",
        DerivativeFilterParams { derivative_time_constant_s: real("s", 0.01, 1e-6, 10.0, "filter time constant T") neutral 0.0 },
        search None, lookalikes [];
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
