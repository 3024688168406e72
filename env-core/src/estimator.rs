//! State estimation from what the rig measures: an extended Kalman filter on
//! the nonlinear rigid body, as a control engineer would put on this rig.
//!
//! # Design
//!
//! - **State** `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]`, theta kept in
//!   (-pi, pi]. The model is the full nonlinear cart-pendulum of
//!   [`crate::dynamics`] (report eqs. 9, 10), with the motor and amplifier of
//!   [`crate::actuator`] (saturation, dead zone, back-EMF, rotor mass) and the
//!   soft-limit switch. A linearization about upright would be wrong with the
//!   pendulum hanging or spinning; the EKF relinearizes at every step, so it
//!   is valid over the whole circle (balance, track and swing-up alike).
//! - **Friction**: the rail's viscous part as modelled; the dry part as the
//!   model's sliding level times `tanh(x_dot / FRICTION_SMOOTHING_M_S)`.
//!   True stick-slip has no derivative at rest; the smooth form keeps the
//!   Jacobian defined, and the process noise covers the difference.
//! - **Prediction** over one control period with the command that reached
//!   the motor in it: the command sent `command_delay_samples` periods
//!   earlier (the profile's `delay`), held (zero-order hold), integrated by
//!   RK4 in [`SUBSTEPS`] substeps. The covariance goes through the Jacobian
//!   of the continuous model (central differences), discretized to third
//!   order, plus process noise. The largest model error is the rail's
//!   stick-slip, a force on the cart, which moves the pendulum too: so the
//!   main process noise is a white force on the cart ([`FORCE_NOISE_N`]),
//!   mapped to both accelerations through the mass matrix at the current
//!   angle, plus a small white torque at the pivot ([`TORQUE_NOISE_N_M`]).
//! - **Measurement**: the encoder x and the potentiometer theta only (the
//!   rig's velocity readings are derived from them and add nothing). The
//!   angle innovation is wrapped to (-pi, pi], so the potentiometer's seam is
//!   no jump. Noise: the profile's sensor noise plus the quantization step's
//!   uniform variance (`lsb^2 / 12`), each at least a floor
//!   ([`MIN_SIGMA_X_M`], [`MIN_SIGMA_THETA_RAD`]) so the filter never trusts
//!   a reading completely. The update uses the Joseph form.
//! - **Jumps**: a tap on the pendulum (or a kick of the benchmark) or the
//!   cart breaking away changes a velocity within a period. When the
//!   innovation of x or theta exceeds [`JUMP_THRESHOLD_SIGMA`] predicted
//!   standard deviations, the velocity it observes gets the spread of a jump
//!   ([`X_DOT_JUMP_M_S`], [`THETA_DOT_JUMP_RAD_S`]) before the correction:
//!   the filter follows the jump in a few periods and stays smooth otherwise.
//! - **Measurement delay**: a reading is `measurement_delay_samples` periods
//!   old. The filter estimates the state at the reading's time, then the
//!   output is predicted forward over the delay with the commands known to
//!   have acted since: the estimate is of the state now.
//! - Not modelled: the amplifier lag (`amp_lag`), the angle offset (the
//!   rig's start-up re-zeros it), stick-slip itself. A non-finite reading
//!   skips the correction; a non-finite estimate restarts from the reading.
//!
//! The estimator uses the nominal model (the profile without randomization),
//! as an engineer designs on the nominal rig.

use nalgebra::{Matrix2, Matrix4, Matrix4x2, Vector2, Vector4};

use crate::actuator::DELAY_CAPACITY;
use crate::model::Model;
use crate::sensors::wrap_angle;

/// RK4 substeps of the prediction over one control period.
pub const SUBSTEPS: usize = 2;
/// Speed below which the modelled dry friction fades out (tanh), m/s.
pub const FRICTION_SMOOTHING_M_S: f64 = 0.02;
/// White force on the cart, process noise, N (unmodelled stick-slip).
pub const FORCE_NOISE_N: f64 = 0.1;
/// White torque at the pivot, process noise, N m (pivot friction, taps).
pub const TORQUE_NOISE_N_M: f64 = 0.002;
/// Innovation (in predicted standard deviations) taken as a velocity jump.
pub const JUMP_THRESHOLD_SIGMA: f64 = 4.0;
/// Spread given to the cart velocity at a detected jump, m/s.
pub const X_DOT_JUMP_M_S: f64 = 0.1;
/// Spread given to the angular velocity at a detected jump, rad/s.
pub const THETA_DOT_JUMP_RAD_S: f64 = 0.5;
/// Floor of the position measurement's standard deviation, m.
pub const MIN_SIGMA_X_M: f64 = 1e-4;
/// Floor of the angle measurement's standard deviation, rad.
pub const MIN_SIGMA_THETA_RAD: f64 = 1e-4;
/// Initial standard deviation of the cart velocity, m/s.
pub const INITIAL_SIGMA_X_DOT_M_S: f64 = 0.1;
/// Initial standard deviation of the angular velocity, rad/s.
pub const INITIAL_SIGMA_THETA_DOT_RAD_S: f64 = 0.5;

/// Sent commands remembered: both delays plus the newest.
const COMMAND_CAPACITY: usize = 2 * DELAY_CAPACITY;

#[derive(Debug, Clone)]
pub struct Estimator {
    model: Model,
    /// Estimate at the newest reading's time.
    z: Vector4<f64>,
    p: Matrix4<f64>,
    r: Matrix2<f64>,
    /// Process noise: white cart force (N) and pivot torque (N m).
    force_noise_n: f64,
    torque_noise_n_m: f64,
    /// Velocity spreads opened at a detected jump.
    x_dot_jump_m_s: f64,
    theta_dot_jump_rad_s: f64,
    /// Sent commands, newest at `head` (A or V).
    commands: [f64; COMMAND_CAPACITY],
    head: usize,
    command_delay: usize,
    measurement_delay: usize,
    /// The estimate of the state now (predicted over the measurement delay).
    out: [f64; 4],
}

impl Estimator {
    pub fn new(model: &Model) -> Self {
        let s = &model.sensors;
        let sigma = |noise: f64, lsb: f64, floor: f64| (noise * noise + lsb * lsb / 12.0).sqrt().max(floor);
        let sx = sigma(s.noise_x_m, s.encoder_m_per_count, MIN_SIGMA_X_M);
        let sth = sigma(s.noise_theta_rad, s.adc_lsb_v * s.pot_rad_per_v, MIN_SIGMA_THETA_RAD);
        Estimator {
            model: *model,
            z: Vector4::zeros(),
            p: Matrix4::identity(),
            r: Matrix2::new(sx * sx, 0.0, 0.0, sth * sth),
            force_noise_n: FORCE_NOISE_N,
            torque_noise_n_m: TORQUE_NOISE_N_M,
            x_dot_jump_m_s: X_DOT_JUMP_M_S,
            theta_dot_jump_rad_s: THETA_DOT_JUMP_RAD_S,
            commands: [0.0; COMMAND_CAPACITY],
            head: 0,
            command_delay: model.amp.command_delay_samples.min(DELAY_CAPACITY - 1),
            measurement_delay: s.measurement_delay_samples.min(DELAY_CAPACITY - 1),
            out: [0.0; 4],
        }
    }

    /// The same filter with other process noise levels (white cart force, N;
    /// white pivot torque, N m), e.g. for a rig with more friction.
    pub fn with_process_noise(mut self, force_n: f64, torque_n_m: f64) -> Self {
        self.force_noise_n = force_n.abs();
        self.torque_noise_n_m = torque_n_m.abs();
        self
    }

    /// The same filter with other velocity spreads at a detected jump (m/s, rad/s).
    pub fn with_jumps(mut self, x_dot_m_s: f64, theta_dot_rad_s: f64) -> Self {
        self.x_dot_jump_m_s = x_dot_m_s.abs();
        self.theta_dot_jump_rad_s = theta_dot_rad_s.abs();
        self
    }

    /// Starts from the first reading, velocities as read (zero on a fresh start).
    pub fn reset(&mut self, reading: &[f64; 4]) {
        let v = |x: f64| if x.is_finite() { x } else { 0.0 };
        self.z = Vector4::new(v(reading[0]), v(reading[1]), wrap_angle(v(reading[2])), v(reading[3]));
        self.p = Matrix4::from_diagonal(&Vector4::new(
            self.r[(0, 0)],
            INITIAL_SIGMA_X_DOT_M_S.powi(2),
            self.r[(1, 1)],
            INITIAL_SIGMA_THETA_DOT_RAD_S.powi(2),
        ));
        self.commands = [0.0; COMMAND_CAPACITY];
        self.head = 0;
        self.out = self.predict_output();
    }

    /// One period: the new reading and the command sent in the period that just ended.
    pub fn update(&mut self, reading: &[f64; 4], command_sent: f64) {
        self.head = (self.head + 1) % COMMAND_CAPACITY;
        self.commands[self.head] = if command_sent.is_finite() { command_sent } else { 0.0 };
        let u = self.sent_ago(self.measurement_delay + self.command_delay);
        self.predict(u);
        if reading[0].is_finite() && reading[2].is_finite() {
            self.correct(reading[0], reading[2]);
        }
        if !(self.z.iter().all(|v| v.is_finite()) && self.p.iter().all(|v| v.is_finite())) {
            self.reset(reading);
            return;
        }
        self.out = self.predict_output();
    }

    /// The estimate `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]` of the
    /// state now, theta in (-pi, pi].
    pub fn estimate(&self) -> [f64; 4] {
        self.out
    }

    /// The command sent `j` periods before the newest one.
    fn sent_ago(&self, j: usize) -> f64 {
        self.commands[(self.head + COMMAND_CAPACITY - j) % COMMAND_CAPACITY]
    }

    fn predict(&mut self, command: f64) {
        let enabled = self.model.motor_enabled(self.z[0]);
        let f = self.transition(&self.z, command, enabled);
        self.z = step(&self.model, &self.z, command, enabled);
        let q = self.process_noise();
        self.p = f * self.p * f.transpose() + q;
    }

    /// Discrete transition matrix: the continuous Jacobian `A` at `z`,
    /// `I + A h + (A h)^2 / 2 + (A h)^3 / 6`.
    fn transition(&self, z: &Vector4<f64>, command: f64, enabled: bool) -> Matrix4<f64> {
        let mut a = Matrix4::zeros();
        for j in 0..4 {
            let h = 1e-6 * z[j].abs().max(1.0);
            let (mut up, mut dn) = (*z, *z);
            up[j] += h;
            dn[j] -= h;
            let col = (derivative(&self.model, &up, command, enabled) - derivative(&self.model, &dn, command, enabled)) / (2.0 * h);
            a.set_column(j, &col);
        }
        let ah = a * self.model.period_s;
        let ah2 = ah * ah;
        Matrix4::identity() + ah + ah2 * 0.5 + ah2 * ah / 6.0
    }

    fn correct(&mut self, x_m: f64, theta_rad: f64) {
        let innovation = Vector2::new(x_m - self.z[0], wrap_angle(theta_rad - self.z[2]));
        self.open_up_on_jumps(&innovation);
        let p = &self.p;
        let s = Matrix2::new(p[(0, 0)], p[(0, 2)], p[(2, 0)], p[(2, 2)]) + self.r;
        let Some(s_inv) = s.try_inverse() else { return };
        let pht = Matrix4x2::from_columns(&[p.column(0).into_owned(), p.column(2).into_owned()]);
        let k = pht * s_inv;
        self.z += k * innovation;
        self.z[2] = wrap_angle(self.z[2]);
        let mut i_kh = Matrix4::<f64>::identity();
        for row in 0..4 {
            i_kh[(row, 0)] -= k[(row, 0)];
            i_kh[(row, 2)] -= k[(row, 1)];
        }
        let joseph: Matrix4<f64> = i_kh * self.p * i_kh.transpose() + k * self.r * k.transpose();
        self.p = (joseph + joseph.transpose()) * 0.5;
    }

    /// A tap on the pendulum or a cart breaking away changes a velocity
    /// within one period, far faster than the small process noise lets the
    /// filter follow. When a channel's innovation is beyond
    /// [`JUMP_THRESHOLD_SIGMA`] of its predicted spread, the covariance gets
    /// that of a velocity jump at the period's start (velocity `jump`,
    /// position `jump * h`, fully correlated) before the correction, so the
    /// very reading that shows the jump corrects the velocity.
    fn open_up_on_jumps(&mut self, innovation: &Vector2<f64>) {
        let jumps = [(0, 1, self.x_dot_jump_m_s), (2, 3, self.theta_dot_jump_rad_s)];
        for (k, (pos, vel, jump)) in jumps.into_iter().enumerate() {
            let spread = (self.p[(pos, pos)] + self.r[(k, k)]).sqrt();
            if innovation[k].abs() > JUMP_THRESHOLD_SIGMA * spread {
                // A jump at the period's start moved the position by jump * h too.
                let (v2, h) = (jump * jump, self.model.period_s);
                self.p[(vel, vel)] += v2;
                self.p[(pos, pos)] += v2 * h * h;
                self.p[(pos, vel)] += v2 * h;
                self.p[(vel, pos)] += v2 * h;
            }
        }
    }

    /// Process noise over one period at the current angle.
    fn process_noise(&self) -> Matrix4<f64> {
        let b = &self.model.body;
        let (th, h) = (self.z[2], self.model.period_s);
        // accelerations per newton on the cart (linear in the force)
        let (x1, t1) = b.accelerations(th, 0.0, 1.0);
        let (x0, t0) = b.accelerations(th, 0.0, 0.0);
        let force = white_input_noise((x1 - x0, t1 - t0), self.force_noise_n.powi(2), h);
        // a pivot torque tau gives theta'' = tau M / det, x'' = -tau m l cos / det
        let c = th.cos();
        let det = b.mass_x_kg * b.pivot_inertia_kg_m2 - (b.ml_kg_m * c).powi(2);
        let g_tau = if det > 0.0 { (-b.ml_kg_m * c / det, b.mass_x_kg / det) } else { (0.0, 0.0) };
        force + white_input_noise(g_tau, self.torque_noise_n_m.powi(2), h)
    }

    /// The filtered state carried forward over the measurement delay.
    fn predict_output(&self) -> [f64; 4] {
        let mut z = self.z;
        for i in 0..self.measurement_delay {
            let u = self.sent_ago(self.measurement_delay + self.command_delay - 1 - i);
            z = step(&self.model, &z, u, self.model.motor_enabled(z[0]));
        }
        [z[0], z[1], wrap_angle(z[2]), z[3]]
    }
}

/// Covariance over one period `h` of white inputs entering as accelerations
/// `g = [x'', theta'']` per unit, spectral density `q`: on each (position,
/// velocity) pair `q g_i g_j [[h^3/3, h^2/2], [h^2/2, h]]`.
fn white_input_noise(g: (f64, f64), q: f64, h: f64) -> Matrix4<f64> {
    let m = [[h.powi(3) / 3.0, h * h / 2.0], [h * h / 2.0, h]];
    let g = [g.0, g.1];
    Matrix4::from_fn(|r, c| q * g[r / 2] * g[c / 2] * m[r % 2][c % 2])
}

/// The estimator's model: time derivative of `z` under the command that
/// reaches the amplifier, with smoothed dry friction.
fn derivative(m: &Model, z: &Vector4<f64>, command: f64, enabled: bool) -> Vector4<f64> {
    let u = if enabled { m.amp.shape(command) } else { 0.0 };
    let v = z[1];
    let sign = if m.friction.has_dry() { (v / FRICTION_SMOOTHING_M_S).tanh() } else { 0.0 };
    let force = m.drive.force_n(u, v) + m.friction.sliding_n(sign, v);
    let (xdd, thdd) = m.body.accelerations(z[2], z[3], force);
    Vector4::new(v, xdd, z[3], thdd)
}

/// One control period of the estimator's model (RK4, [`SUBSTEPS`] substeps).
fn step(m: &Model, z: &Vector4<f64>, command: f64, enabled: bool) -> Vector4<f64> {
    let h = m.period_s / SUBSTEPS as f64;
    let f = |z: &Vector4<f64>| derivative(m, z, command, enabled);
    let mut z = *z;
    for _ in 0..SUBSTEPS {
        let k1 = f(&z);
        let k2 = f(&(z + k1 * (0.5 * h)));
        let k3 = f(&(z + k2 * (0.5 * h)));
        let k4 = f(&(z + k3 * h));
        z += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    z
}
