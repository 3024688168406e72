//! An independent reference simulator of the rig, for test data.
//!
//! Why: logs made by env-core and fitted with env-core prove the workflow,
//! not the model (an inverse crime). This engine shares no code with
//! env-core: its own equations (Lagrange, rod pendulum), its own integrator
//! (semi-implicit Euler at 10 kHz), its own stick-slip rule (the cart sticks
//! when a substep's velocity changes sign, and breaks away when the force the
//! rail must hold exceeds the breakaway), its own amplifier and its own
//! sensor layer (centred encoder counts, a wrapped potentiometer through a
//! 16-bit ADC, Box-Muller noise from xorshift, a backward-Euler filtered
//! derivative). Parameters come from ../shared/reference/thesis-numbers.md,
//! with report-rig's friction choice (5.29 N sliding, 5.715 N breakaway, no
//! current dead zone) and its one-sample command delay. Current drive only.

#![allow(dead_code)]

use std::f64::consts::PI;

use sysid::Log;

/// Physical and sensor parameters of the reference rig.
#[derive(Debug, Clone, Copy)]
pub struct RigParams {
    pub cart_mass_kg: f64,
    pub pendulum_mass_kg: f64,
    /// Pivot to centre of mass, l = L/2.
    pub com_m: f64,
    pub gravity_m_s2: f64,
    pub torque_constant_n_m_per_a: f64,
    pub pulley_radius_m: f64,
    pub rotor_inertia_kg_m2: f64,
    pub rail_viscous_n_s_per_m: f64,
    pub bearing_damping_n_m_s_per_rad: f64,
    pub coulomb_n: f64,
    pub breakaway_n: f64,
    /// Stribeck speed, m/s (0: none): a sliding cart's dry friction falls
    /// from the breakaway to Coulomb as its speed rises past it.
    pub stribeck_velocity_m_s: f64,
    pub pivot_damping_n_m_s_per_rad: f64,
    /// Dry friction torque of the pivot bearing, N m: a hard sign of the
    /// angular velocity (env-core smooths its own with tanh).
    pub pivot_coulomb_n_m: f64,
    pub dead_zone_a: f64,
    pub max_current_a: f64,
    pub command_delay_samples: usize,
    pub amp_time_constant_s: f64,
    pub soft_limit_m: f64,
    pub angle_offset_rad: f64,
    pub encoder_m_per_count: f64,
    pub pot_rad_per_v: f64,
    pub adc_bits: u32,
    pub adc_range_v: f64,
    pub noise_theta_rad: f64,
    pub derivative_time_constant_s: f64,
    pub period_s: f64,
    /// The amplifier drives the motor's voltage (report 4.2.2), not its
    /// current: the motor current is (V - k_e omega) / R, so the cart's
    /// speed brakes it (back-EMF).
    pub voltage_drive: bool,
    pub armature_resistance_ohm: f64,
    pub back_emf_v_s_per_rad: f64,
    pub max_voltage_v: f64,
    pub dead_zone_v: f64,
    /// Integration substeps per sample period.
    pub substeps: usize,
}

impl RigParams {
    /// The report's rig (thesis-numbers.md) as report-rig counts it.
    pub fn thesis() -> RigParams {
        RigParams {
            cart_mass_kg: 1.3032,
            pendulum_mass_kg: 0.277,
            com_m: 0.434,
            gravity_m_s2: 9.80655,
            torque_constant_n_m_per_a: 0.0592,
            pulley_radius_m: 0.026,
            rotor_inertia_kg_m2: 3.5e-5,
            rail_viscous_n_s_per_m: 5.1343,
            bearing_damping_n_m_s_per_rad: 7.64e-5,
            coulomb_n: 5.29,
            breakaway_n: 5.715,
            stribeck_velocity_m_s: 0.0,
            pivot_damping_n_m_s_per_rad: 0.0,
            pivot_coulomb_n_m: 0.0,
            dead_zone_a: 0.0,
            max_current_a: 12.0,
            command_delay_samples: 1,
            amp_time_constant_s: 0.0,
            soft_limit_m: 0.5,
            angle_offset_rad: 0.0,
            encoder_m_per_count: 0.000327,
            pot_rad_per_v: 0.314,
            adc_bits: 16,
            adc_range_v: 10.0,
            noise_theta_rad: 5e-4,
            derivative_time_constant_s: 0.01,
            period_s: 0.005,
            voltage_drive: false,
            armature_resistance_ohm: 1.1,
            back_emf_v_s_per_rad: 0.0592,
            max_voltage_v: 36.0,
            dead_zone_v: 0.87,
            substeps: 50,
        }
    }

    /// Cart mass plus the rotor inertia seen at the belt, kg.
    fn cart_inertia_kg(&self) -> f64 {
        self.cart_mass_kg + self.rotor_inertia_kg_m2 / (self.pulley_radius_m * self.pulley_radius_m)
    }

    /// Rail viscous friction plus bearing damping seen at the belt, N s/m.
    fn viscous_n_s_per_m(&self) -> f64 {
        self.rail_viscous_n_s_per_m + self.bearing_damping_n_m_s_per_rad / (self.pulley_radius_m * self.pulley_radius_m)
    }

    /// The report's rig on its voltage amplifier (Table 1's R and k_e,
    /// 4.2.2's 0.87 V dead zone, the KEPCO's 36 V).
    pub fn thesis_voltage() -> RigParams {
        RigParams { voltage_drive: true, ..RigParams::thesis() }
    }

    /// Amplifier output for a command (A, or V on the voltage drive):
    /// clipped, then the dead zone removed.
    fn amplifier_out(&self, u: f64) -> f64 {
        let (limit, dead) = if self.voltage_drive { (self.max_voltage_v, self.dead_zone_v) } else { (self.max_current_a, self.dead_zone_a) };
        let c = u.max(-limit).min(limit);
        if c.abs() <= dead {
            0.0
        } else {
            c - dead * c.signum()
        }
    }

    /// The belt's force on the cart for the amplifier output `out` (A or V)
    /// at cart speed `v_m_s`. On the voltage drive the motor current is the
    /// armature's Ohm's law with the back-EMF of the shaft speed v / r
    /// (inductance neglected: L/R is far below a substep).
    fn drive_force_n(&self, out: f64, v_m_s: f64) -> f64 {
        let r = self.pulley_radius_m;
        let current_a = if self.voltage_drive {
            (out - self.back_emf_v_s_per_rad * v_m_s / r) / self.armature_resistance_ohm
        } else {
            out
        };
        current_a * self.torque_constant_n_m_per_a / r
    }
}

/// True state plus the stick flag.
#[derive(Debug, Clone, Copy)]
struct Body {
    x_m: f64,
    v_m_s: f64,
    th_rad: f64,
    w_rad_s: f64,
    stuck: bool,
}

/// The pivot's friction torque, N m: viscous plus dry (zero at rest).
fn pivot_friction_n_m(p: &RigParams, w_rad_s: f64) -> f64 {
    let dry = if w_rad_s == 0.0 { 0.0 } else { p.pivot_coulomb_n_m * w_rad_s.signum() };
    p.pivot_damping_n_m_s_per_rad * w_rad_s + dry
}

/// Accelerations of cart and pendulum for a drive force and a rail
/// friction force (both on the cart), from the 2x2 mass matrix.
fn accelerations(p: &RigParams, b: &Body, drive_n: f64, friction_n: f64) -> (f64, f64) {
    let (m, l) = (p.pendulum_mass_kg, p.com_m);
    let j_pivot = m * l * l / 3.0 + m * l * l;
    let (s, c) = b.th_rad.sin_cos();
    let a11 = p.cart_inertia_kg() + m;
    let a12 = m * l * c;
    let r1 = drive_n - friction_n - p.viscous_n_s_per_m() * b.v_m_s + m * l * s * b.w_rad_s * b.w_rad_s;
    let r2 = m * p.gravity_m_s2 * l * s - pivot_friction_n_m(p, b.w_rad_s);
    let det = a11 * j_pivot - a12 * a12;
    ((r1 * j_pivot - a12 * r2) / det, (a11 * r2 - a12 * r1) / det)
}

/// The force the rail must hold to keep a stuck cart still (ẍ = 0).
fn holding_force_n(p: &RigParams, b: &Body, drive_n: f64) -> f64 {
    let (m, l) = (p.pendulum_mass_kg, p.com_m);
    let j_pivot = m * l * l / 3.0 + m * l * l;
    let (s, c) = b.th_rad.sin_cos();
    let w_dot = (m * p.gravity_m_s2 * l * s - pivot_friction_n_m(p, b.w_rad_s)) / j_pivot;
    drive_n - m * l * c * w_dot + m * l * s * b.w_rad_s * b.w_rad_s
}

/// The dry friction on a cart sliding at `speed_m_s`, N: Coulomb's level,
/// or with a Stribeck speed the breakaway decaying to it as a Gaussian of
/// the speed over the Stribeck speed.
fn sliding_dry_n(p: &RigParams, speed_m_s: f64) -> f64 {
    if p.stribeck_velocity_m_s <= 0.0 {
        return p.coulomb_n;
    }
    let q = speed_m_s / p.stribeck_velocity_m_s;
    p.coulomb_n + (p.breakaway_n - p.coulomb_n) / (q * q).exp()
}

/// One semi-implicit Euler substep with the stick-slip rule.
fn substep(p: &RigParams, b: &mut Body, drive_n: f64, h: f64) {
    if b.stuck {
        let hold = holding_force_n(p, b, drive_n);
        if hold.abs() <= p.breakaway_n {
            let (_, w_dot) = accelerations(p, b, drive_n, hold);
            b.w_rad_s += h * w_dot;
            b.th_rad += h * b.w_rad_s;
            return;
        }
        b.stuck = false;
        // Breaking away: sliding friction opposes the impending motion.
        let (a, w_dot) = accelerations(p, b, drive_n, sliding_dry_n(p, 0.0) * hold.signum());
        b.v_m_s += h * a;
        b.w_rad_s += h * w_dot;
    } else {
        let v0 = b.v_m_s;
        let (a, w_dot) = accelerations(p, b, drive_n, sliding_dry_n(p, v0.abs()) * v0.signum());
        b.v_m_s += h * a;
        b.w_rad_s += h * w_dot;
        if v0 != 0.0 && b.v_m_s * v0 <= 0.0 {
            b.v_m_s = 0.0;
            b.stuck = true;
        }
    }
    b.x_m += h * b.v_m_s;
    b.th_rad += h * b.w_rad_s;
}

/// xorshift64* with Box-Muller normals.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform(), self.uniform());
        (-2.0 * a.ln()).sqrt() * (2.0 * PI * b).cos()
    }
}

fn wrap(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI { w + 2.0 * PI } else { w }
}

/// The sensor layer: encoder, potentiometer through the ADC, derivatives.
struct Sensors {
    noise: Noise,
    prev: Option<(f64, f64)>,
    theta_dot_f: f64,
}

impl Sensors {
    fn read(&mut self, p: &RigParams, b: &Body) -> [f64; 4] {
        let x = (b.x_m / p.encoder_m_per_count).round() * p.encoder_m_per_count;
        let lsb_v = 2.0 * p.adc_range_v / (1u64 << p.adc_bits) as f64;
        let angle = wrap(b.th_rad + p.angle_offset_rad + p.noise_theta_rad * self.noise.normal());
        let volts = (angle / p.pot_rad_per_v).clamp(-p.adc_range_v, p.adc_range_v);
        let th = wrap((volts / lsb_v).round() * lsb_v * p.pot_rad_per_v);
        let (xd, thd) = match self.prev {
            None => (0.0, 0.0),
            Some((px, pth)) => {
                let raw = wrap(th - pth) / p.period_s;
                let tf = p.derivative_time_constant_s;
                self.theta_dot_f = (tf * self.theta_dot_f + p.period_s * raw) / (tf + p.period_s);
                ((x - px) / p.period_s, self.theta_dot_f)
            }
        };
        self.prev = Some((x, th));
        [x, xd, th, thd]
    }
}

/// Runs the rig for `n` periods from `b` and logs it as the rig would.
/// Each period, `disturb(t, body)` may change the body (a tap), the sensors
/// read, and `command(k, reading)` gives the command sent; it reaches the
/// amplifier `command_delay_samples` periods later.
fn run(p: &RigParams, mut b: Body, n: usize, seed: u64, mut disturb: impl FnMut(f64, &mut Body), mut command: impl FnMut(usize, &[f64; 4]) -> f64) -> Log {
    let mut sensors = Sensors { noise: Noise(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1), prev: None, theta_dot_f: 0.0 };
    let mut log = Log { x_dot_m_s: Some(vec![]), theta_dot_rad_s: Some(vec![]), ..Log::default() };
    let mut sent: Vec<f64> = Vec::with_capacity(n);
    let mut amp = 0.0;
    let h = p.period_s / p.substeps as f64;
    for k in 0..n {
        let t = k as f64 * p.period_s;
        disturb(t, &mut b);
        let obs = sensors.read(p, &b);
        let u = command(k, &obs);
        sent.push(u);
        log.t_s.push(t);
        log.u.push(u);
        log.x_m.push(obs[0]);
        log.x_dot_m_s.as_mut().unwrap().push(obs[1]);
        log.theta_rad.push(obs[2]);
        log.theta_dot_rad_s.as_mut().unwrap().push(obs[3]);
        let applied = if k >= p.command_delay_samples { sent[k - p.command_delay_samples] } else { 0.0 };
        let target = p.amplifier_out(applied);
        for _ in 0..p.substeps {
            amp = if p.amp_time_constant_s > 0.0 { target + (amp - target) * (-h / p.amp_time_constant_s).exp() } else { target };
            // Past the soft limit the amplifier holds 0 (A, or V: the
            // voltage drive's shorted motor still brakes by its back-EMF).
            let live = b.x_m.abs() < p.soft_limit_m;
            let drive_n = p.drive_force_n(if live { amp } else { 0.0 }, b.v_m_s);
            substep(p, &mut b, drive_n, h);
        }
    }
    log
}

/// Runs the rig open loop: `pattern[k]` minus `centering_a_per_m` times the
/// measured x (so a long log stays off the soft limit), from `start`
/// (x, v, theta, omega). Returns the log as the rig would write it.
pub fn run_open_loop(p: &RigParams, pattern: &[f64], centering_a_per_m: f64, start: [f64; 4], seed: u64) -> Log {
    let b = Body { x_m: start[0], v_m_s: start[1], th_rad: start[2], w_rad_s: start[3], stuck: start[1] == 0.0 };
    run(p, b, pattern.len(), seed, |_, _| {}, |k, obs| pattern[k] - centering_a_per_m * obs[0])
}

/// The standard open-loop test log: sysid's mixed excitation (steps, ramps,
/// chirp, PRBS, small commands) for `seconds`, hanging pendulum at rest; at
/// 4 A with 2 A/m of centering, or on the voltage drive at `sysid synth`'s
/// amplitude and centering for it (only the command pattern is sysid's).
pub fn mix_log(p: &RigParams, seconds: f64, seed: u64) -> Log {
    let (amplitude, centering) = if p.voltage_drive {
        let v = env_core::Actuation::Voltage;
        (sysid::default_amplitude(v), sysid::centering_gain_per_m(v))
    } else {
        (4.0, 2.0)
    };
    let pattern = sysid::excitation(sysid::Excitation::Mix, amplitude, seconds, p.period_s);
    run_open_loop(p, &pattern, centering, [0.0, 0.0, PI, 0.0], seed)
}

/// A tap on the pendulum: at `time_s` its angular velocity jumps by `delta_rad_s`.
#[derive(Debug, Clone, Copy)]
pub struct Tap {
    pub time_s: f64,
    pub delta_rad_s: f64,
}

/// Taps every 3 s from 1.37 s, alternating +-0.3 rad/s: placed off any
/// 40-sample grid, as a hand on a real rig would be.
pub fn default_taps(seconds: f64) -> Vec<Tap> {
    (0..).map(|k| (k, 1.37 + 3.0 * k as f64)).take_while(|(_, t)| *t < seconds)
        .map(|(k, t)| Tap { time_s: t, delta_rad_s: if k % 2 == 0 { 0.3 } else { -0.3 } })
        .collect()
}

/// The report's best controller on the rig, written here from the report
/// (Table 7 "current, dead zone, filtered" gains; Appendix Ie force map:
/// no command for |F| <= 1 N, else I = 0.482 F +- 2.51 A), over the
/// measured [x, x_dot, theta, theta_dot].
fn report_lqr_a(obs: &[f64; 4]) -> f64 {
    const K: [f64; 4] = [-7.2231, -15.9656, -77.7324, -17.5079];
    let force_n: f64 = -(0..4).map(|i| K[i] * obs[i]).sum::<f64>();
    if force_n.abs() <= 1.0 {
        0.0
    } else {
        0.482 * force_n + 2.51 * force_n.signum()
    }
}

/// The report's voltage controller (Table 7 "voltage, filtered" gains, in
/// volts, no dead-zone compensation) over the measured state.
fn report_lqr_v(obs: &[f64; 4]) -> f64 {
    const K: [f64; 4] = [-19.3516, -22.2838, -79.3598, -18.0547];
    -(0..4).map(|i| K[i] * obs[i]).sum::<f64>()
}

/// Balances the reference rig with the report's controller for its drive for `seconds`,
/// from theta0 = 0.05 rad, with `taps`. Returns the log as the rig writes it.
pub fn balance_log(p: &RigParams, seconds: f64, taps: &[Tap], seed: u64) -> Log {
    balance_log_tracking(p, seconds, taps, None, seed)
}

/// A cart reference for a balancing run: x_ref(t) = amplitude sin(2 pi t / period).
#[derive(Debug, Clone, Copy)]
pub struct SineReference {
    pub amplitude_m: f64,
    pub period_s: f64,
}

impl SineReference {
    /// x_ref (m) and its rate (m/s) at `t_s`.
    fn at(&self, t_s: f64) -> (f64, f64) {
        let w = 2.0 * PI / self.period_s;
        (self.amplitude_m * (w * t_s).sin(), self.amplitude_m * w * (w * t_s).cos())
    }
}

/// [`balance_log`] with the controller tracking `reference` (its x and
/// x_dot errors fed back in place of x and x_dot). Why: tracking a cart
/// sine makes the balanced pendulum swing (theta_dot ~0.5 rad/s rms for
/// 0.15 m every 1.5 s, against ~0.08 with taps alone), and torques that
/// grow with the swing rate (pivot damping) show only then.
pub fn balance_log_tracking(p: &RigParams, seconds: f64, taps: &[Tap], reference: Option<SineReference>, seed: u64) -> Log {
    let b = Body { x_m: 0.0, v_m_s: 0.0, th_rad: 0.05, w_rad_s: 0.0, stuck: true };
    let n = (seconds / p.period_s).round() as usize;
    let tap = |t: f64, body: &mut Body| {
        for tap in taps.iter().filter(|tap| tap.time_s >= t && tap.time_s < t + p.period_s) {
            body.w_rad_s += tap.delta_rad_s;
        }
    };
    let voltage = p.voltage_drive;
    let period_s = p.period_s;
    run(p, b, n, seed, tap, |k, obs| {
        let (x_ref, v_ref) = reference.map_or((0.0, 0.0), |r| r.at(k as f64 * period_s));
        let error = [obs[0] - x_ref, obs[1] - v_ref, obs[2], obs[3]];
        if voltage {
            report_lqr_v(&error)
        } else {
            report_lqr_a(&error)
        }
    })
}
