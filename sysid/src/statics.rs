//! The report's own static measurements as experiments for the same loop.
//!
//! No time series here: each row is a steady state, predicted by the
//! steady-state parts of the compiled model (the amplifier shape, the drive
//! force, the rail friction), so the fitted numbers are the simulator's own
//! parameters. Rows are independent measurements: no held-out split, the
//! information criterion and the gain threshold decide.

use env_core::{Actuation, EffectId, Model, Profile};

use crate::experiment::Experiment;

/// Report Table 2: current fed (A) vs force held by a strain gauge with the
/// cart blocked (N), mean of two trials.
pub const TABLE2_CURRENT_A_FORCE_N: [(f64, f64); 12] = [
    (1.0, 0.0),
    (2.0, 0.0),
    (3.0, 2.075),
    (4.0, 2.9),
    (5.0, 5.375),
    (6.0, 7.15),
    (7.0, 8.475),
    (8.0, 10.95),
    (9.0, 12.9),
    (10.0, 15.75),
    (11.0, 17.45),
    (12.0, 20.5),
];

/// Report Table 5: constant voltage (V) vs steady cart velocity (m/s), cart alone.
pub const TABLE5_VOLTAGE_V_SPEED_M_S: [(f64, f64); 10] = [
    (4.57031, 0.065345),
    (5.32617, 0.179699),
    (5.73047, 0.245044),
    (5.7832, 0.277717),
    (6.04688, 0.294053),
    (6.16992, 0.343062),
    (6.83789, 0.490088),
    (7.7138, 0.70246),
    (7.80469, 0.718796),
    (9.94922, 1.19255),
];

/// Table 9's bearing damping B_m, N m s/rad: with it the report's
/// beta = k_T k_e/(r_m^2 R) + B_m/r_m^2 = 5.053 N s/m (eq. 36).
pub const TABLE9_BEARING_DAMPING: f64 = 2.3e-4;

/// Table 2: with the cart blocked, the gauge holds the motor's force.
pub struct BlockedCart {
    pub rows: Vec<(f64, f64)>,
}

impl BlockedCart {
    pub fn table2() -> BlockedCart {
        BlockedCart { rows: TABLE2_CURRENT_A_FORCE_N.to_vec() }
    }

    /// The nominal model for Table 2: report-rig in current mode, no dead zone.
    pub fn nominal() -> Profile {
        let mut p = Profile::report_rig();
        p.name = "table2-nominal".into();
        p.actuation = Actuation::Current;
        p.set_on(EffectId::DeadZone, false);
        p
    }

    /// Held force predicted for a commanded current: amplifier shape, then drive at rest.
    pub fn predict_force_n(model: &Model, current_a: f64) -> f64 {
        model.drive.force_n(model.amp.shape(current_a), 0.0)
    }
}

impl RowTable for BlockedCart {
    const CHANNEL: &'static str = "force_n";
    fn rows(&self) -> &[(f64, f64)] {
        &self.rows
    }
    /// Rows are (current A, held force N).
    fn measured_of(row: (f64, f64)) -> f64 {
        row.1
    }
    fn residual(model: &Model, (current_a, force_n): (f64, f64)) -> f64 {
        Self::predict_force_n(model, current_a) - force_n
    }
    fn why_not(id: EffectId) -> Option<String> {
        match id {
            EffectId::DeadZone | EffectId::Saturation => None,
            _ => Some("no effect on the force a blocked cart holds at a constant current".into()),
        }
    }
}

/// Table 5: the cart alone sliding at a steady speed under a constant voltage.
pub struct SteadySpeed {
    pub rows: Vec<(f64, f64)>,
}

impl SteadySpeed {
    pub fn table5() -> SteadySpeed {
        SteadySpeed { rows: TABLE5_VOLTAGE_V_SPEED_M_S.to_vec() }
    }

    /// The nominal model for Table 5: report-rig in voltage mode, cart alone,
    /// no rail friction and no dead zone (the report's eq. 36 model), bearing
    /// damping at Table 9's value for when viscous friction is added.
    pub fn nominal() -> Profile {
        let mut p = Profile::report_rig();
        p.name = "table5-nominal".into();
        p.actuation = Actuation::Voltage;
        p.set("rig.pendulum_mass_kg", 0.0).expect("valid");
        for id in [EffectId::Viscous, EffectId::Coulomb, EffectId::Stiction, EffectId::DeadZone] {
            p.set_on(id, false);
        }
        p.set("effects.viscous.bearing_damping_n_m_s_per_rad", TABLE9_BEARING_DAMPING).expect("valid");
        p
    }

    /// The voltage that holds the cart at steady speed `v`: drive force
    /// equals rail friction, through the amplifier's dead zone.
    pub fn predict_command_v(model: &Model, speed_m_s: f64) -> f64 {
        let friction = model.friction.sliding_n(1.0, speed_m_s);
        let out = (model.drive.damping_n_s_per_m * speed_m_s - friction) / model.drive.gain_n_per_unit;
        out + model.amp.dead_zone
    }

    /// Normal force of the cart on the rail, N (Table 5's mu_c = F_c / this).
    pub fn normal_force_n(profile: &Profile) -> f64 {
        profile.rig_constants().cart_mass_kg * profile.rig_constants().gravity_m_s2
    }
}

impl RowTable for SteadySpeed {
    const CHANNEL: &'static str = "command_v";
    fn rows(&self) -> &[(f64, f64)] {
        &self.rows
    }
    /// Rows are (voltage V, steady speed m/s).
    fn measured_of(row: (f64, f64)) -> f64 {
        row.0
    }
    fn residual(model: &Model, (command_v, speed_m_s): (f64, f64)) -> f64 {
        Self::predict_command_v(model, speed_m_s) - command_v
    }
    fn why_not(id: EffectId) -> Option<String> {
        use EffectId::*;
        match id {
            Viscous | Coulomb | BackEmf => None,
            DeadZone => Some("at a steady speed a voltage dead zone acts exactly as Coulomb friction of alpha x dead zone: not separable from these rows, so Coulomb is tried".into()),
            Stiction | Stribeck => Some("a cart sliding at a steady speed shows no breakaway".into()),
            Saturation => Some("every row is far below the amplifier limit".into()),
            _ => Some("no effect on a steady state".into()),
        }
    }
}

/// A static test of independent rows, one measured channel: what
/// [`BlockedCart`] and [`SteadySpeed`] share. Each row is predicted from the
/// compiled model alone; no row is held out (the information criterion
/// decides) and the printed values carry no noise floor.
trait RowTable: Sync {
    const CHANNEL: &'static str;
    fn rows(&self) -> &[(f64, f64)];
    /// The measured value of a row.
    fn measured_of(row: (f64, f64)) -> f64;
    /// Prediction minus measurement for a row.
    fn residual(model: &Model, row: (f64, f64)) -> f64;
    /// Why an effect cannot be identified from these rows, if it cannot.
    fn why_not(id: EffectId) -> Option<String>;
}

impl<T: RowTable> Experiment for T {
    fn channel_names(&self) -> Vec<&'static str> {
        vec![T::CHANNEL]
    }
    fn measured(&self) -> Vec<Vec<f64>> {
        vec![self.rows().iter().map(|r| T::measured_of(*r)).collect()]
    }
    fn residuals(&self, profile: &Profile) -> Option<Vec<Vec<f64>>> {
        let m = Model::from_profile(profile).ok()?;
        Some(vec![self.rows().iter().map(|r| T::residual(&m, *r)).collect()])
    }
    fn held_out(&self) -> Vec<bool> {
        vec![false; self.rows().len()]
    }
    fn floors(&self) -> Vec<f64> {
        vec![0.0]
    }
    fn why_not_identifiable(&self, id: EffectId, _: &Profile) -> Option<String> {
        T::why_not(id)
    }
    /// The report's tables identify what Table 1's constants leave out; the
    /// constants that are on (back-EMF from the motor's data sheet) are not
    /// refitted, or Table 5's viscous term would trade against back-EMF.
    fn can_refit(&self, _id: EffectId) -> bool {
        false
    }
}
