//! Start-up and reset: a state machine with a timeout at every stage, run
//! before a policy gets the motor.
//!
//! 1. `CheckSensors`: frames arrive, no fault latched, the ADC is not railed.
//! 2. `CheckSigns`: a short current pulse each way. The encoder must count up
//!    under a positive current, and the angle must move the way the model
//!    says a hanging pendulum moves when the cart is pushed; a reversed
//!    encoder or potentiometer stops here, before the policy runs.
//! 3. `Home`: the encoder zero at the track centre. Simplified: the zero is
//!    taken from the configuration (homing to the rail ends needs the rig's
//!    end switches; in the simulator the soft limit cuts the motor at
//!    +-0.5 m, so the cart could not drive back from an end).
//! 4. `Centre`: drive slowly towards x = 0 until within tolerance.
//! 5. `WaitAtRest`: the pendulum hangs still and the cart stands for a while.
//! 6. `ReZero`: the mean hanging angle becomes the potentiometer offset.
//! 7. `WaitInRange` (balancing tasks): a person brings the pendulum up; it
//!    must stay within the policy's range for a while. Then `Ready`.
//!
//! A quick reset between episodes (`StartupConfig::quick`) keeps the
//! calibration: sensors, home, centre, then `WaitInRange` (balancing) or
//! `WaitAtRest` (swing-up).
//!
//! The machine is pure logic ([`Startup::step`] per sensor frame);
//! [`run`] drives it over a link.

use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use env_core::sensors::wrap_angle;
use env_core::Model;

use crate::convert::{AmpCoding, Calibration, RawToObservation};
use crate::protocol::{status, CommandFrame, Message, SensorFrame};
use crate::transport::Link;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    CheckSensors,
    CheckSigns,
    Home,
    Centre,
    WaitAtRest,
    ReZero,
    WaitInRange,
    Ready,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StartupConfig {
    /// Seconds each stage may take before start-up fails, by stage.
    pub timeout_check_s: f64,
    pub timeout_signs_s: f64,
    pub timeout_centre_s: f64,
    pub timeout_rest_s: f64,
    pub timeout_in_range_s: f64,
    /// Current of the sign pulses and of centring, A: above the rail's
    /// breakaway (2.51 A on the report's rig), well below the limit.
    pub probe_current_a: f64,
    /// Length of each sign pulse, s.
    pub probe_s: f64,
    pub centre_tolerance_m: f64,
    /// At rest: the angle stays within this band and the cart stands
    /// (|x_dot| below `rest_x_dot_m_s`) for `rest_hold_s`.
    pub rest_band_rad: f64,
    pub rest_x_dot_m_s: f64,
    pub rest_hold_s: f64,
    /// Averaging time of the re-zero, s.
    pub rezero_s: f64,
    /// Balancing: |theta| within this for `in_range_hold_s` (None: skip the stage).
    pub in_range_rad: Option<f64>,
    pub in_range_hold_s: f64,
    /// The encoder count at the track centre (see `Home`).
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
            timeout_centre_s: 30.0,
            timeout_rest_s: 60.0,
            timeout_in_range_s: 120.0,
            probe_current_a: 3.0,
            probe_s: 0.15,
            centre_tolerance_m: 0.01,
            rest_band_rad: 0.01,
            rest_x_dot_m_s: 1e-9,
            rest_hold_s: 0.5,
            rezero_s: 0.5,
            in_range_rad: Some(0.1),
            in_range_hold_s: 0.2,
            encoder_zero_counts: 0,
            angle_offset_rad: 0.0,
            quick: false,
        }
    }
}

/// What the machine asks of the amplifier this period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action {
    /// Amplifier command, A or V.
    pub command: f64,
    pub enable: bool,
}

const IDLE: Action = Action { command: 0.0, enable: false };

/// Why start-up stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum StartupError {
    Timeout { stage: Stage, seconds: f64 },
    EncoderReversed { counts: i64 },
    PotentiometerReversed { delta_rad: f64 },
    NoMotion { counts: i64 },
    SensorFault(String),
    Stopped,
    Link(String),
}

impl std::fmt::Display for StartupError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StartupError::Timeout { stage, seconds } => write!(f, "start-up: stage {stage:?} did not finish within {seconds} s"),
            StartupError::EncoderReversed { counts } => {
                write!(f, "start-up: encoder reversed: a positive current moved it {counts} counts")
            }
            StartupError::PotentiometerReversed { delta_rad } => write!(
                f,
                "start-up: potentiometer reversed: pushing the cart moved the hanging pendulum by {delta_rad:+.4} rad, against the model"
            ),
            StartupError::NoMotion { counts } => {
                write!(f, "start-up: the cart did not move under the probe current ({counts} counts): motor or amplifier off?")
            }
            StartupError::SensorFault(s) => write!(f, "start-up: sensor check failed: {s}"),
            StartupError::Stopped => write!(f, "start-up stopped by the user (Ctrl-C)"),
            StartupError::Link(e) => write!(f, "start-up: link error: {e}"),
        }
    }
}

/// The start-up state machine.
pub struct Startup {
    pub cfg: StartupConfig,
    pub stage: Stage,
    period_s: f64,
    /// Samples since the stage began.
    n: u64,
    /// Samples the current condition has held.
    held: u64,
    /// Sign of theta's acceleration when a hanging pendulum's cart is pushed +x.
    expected_theta_sign: f64,
    start_counts: i64,
    start_theta: f64,
    theta_moved: f64,
    sum_sin: f64,
    sum_cos: f64,
    pub calibration: Calibration,
    convert: RawToObservation,
}

impl Startup {
    pub fn new(model: &Model, cfg: StartupConfig) -> Result<Startup, String> {
        // Ask the model which way theta goes: hanging, at rest, cart pushed +x.
        let (_, th_dd) = model.body.accelerations(PI, 0.0, 1.0);
        let calibration = Calibration { encoder_zero_counts: cfg.encoder_zero_counts, angle_offset_rad: cfg.angle_offset_rad };
        Ok(Startup {
            expected_theta_sign: th_dd.signum(),
            period_s: model.period_s,
            stage: Stage::CheckSensors,
            n: 0,
            held: 0,
            start_counts: 0,
            start_theta: 0.0,
            theta_moved: 0.0,
            sum_sin: 0.0,
            sum_cos: 0.0,
            calibration,
            convert: RawToObservation::new(model, calibration)?,
            cfg,
        })
    }

    fn next(&mut self, stage: Stage) {
        self.stage = stage;
        self.n = 0;
        self.held = 0;
    }

    fn secs(&self, samples: u64) -> f64 {
        samples as f64 * self.period_s
    }

    fn samples(&self, s: f64) -> u64 {
        (s / self.period_s).round().max(1.0) as u64
    }

    /// One sensor frame in, one action out; `Err` ends start-up (zero the motor).
    pub fn step(&mut self, f: &SensorFrame) -> Result<Action, StartupError> {
        self.n += 1;
        let obs = self.convert.observe(f.encoder_counts as i64, f.adc_angle_code as i64, 1);
        let (x, x_dot, th, th_dot) = (obs[0], obs[1], obs[2], obs[3]);
        let counts = f.encoder_counts as i64;
        let timeout = |s: &Self, limit: f64| -> Result<(), StartupError> {
            if s.secs(s.n) > limit {
                Err(StartupError::Timeout { stage: s.stage, seconds: limit })
            } else {
                Ok(())
            }
        };
        match self.stage {
            Stage::CheckSensors => {
                timeout(self, self.cfg.timeout_check_s)?;
                if f.status & status::FAULT != 0 && f.fault != crate::protocol::FaultCode::Watchdog {
                    return Err(StartupError::SensorFault(format!("rig reports fault {:?}", f.fault)));
                }
                if f.adc_angle_code.unsigned_abs() >= crate::convert::FULL_SCALE_CODE as u32 {
                    return Err(StartupError::SensorFault(format!("ADC railed at code {}", f.adc_angle_code)));
                }
                self.held += 1;
                if self.held >= 10 {
                    self.next(if self.cfg.quick { Stage::Home } else { Stage::CheckSigns });
                    self.start_counts = counts;
                    self.start_theta = th;
                    self.theta_moved = 0.0;
                }
                Ok(IDLE)
            }
            Stage::CheckSigns => {
                timeout(self, self.cfg.timeout_signs_s)?;
                let pulse = self.samples(self.cfg.probe_s);
                let d_th = wrap_angle(th - self.start_theta);
                if self.n <= pulse {
                    // Track the largest angle excursion while pushing +x.
                    if d_th.abs() > self.theta_moved.abs() {
                        self.theta_moved = d_th;
                    }
                    return Ok(Action { command: self.cfg.probe_current_a, enable: true });
                }
                if self.n == pulse + 1 {
                    let moved = counts - self.start_counts;
                    if moved.abs() < 3 {
                        return Err(StartupError::NoMotion { counts: moved });
                    }
                    if moved < 0 {
                        return Err(StartupError::EncoderReversed { counts: moved });
                    }
                    if self.theta_moved.abs() < 0.002 || self.theta_moved.signum() != self.expected_theta_sign {
                        return Err(StartupError::PotentiometerReversed { delta_rad: self.theta_moved });
                    }
                }
                if self.n <= 2 * pulse {
                    // The same pulse back, to stop the cart where it started.
                    return Ok(Action { command: -self.cfg.probe_current_a, enable: true });
                }
                self.next(Stage::Home);
                Ok(IDLE)
            }
            Stage::Home => {
                // Simplified: the zero comes from the configuration (module docs).
                self.calibration.encoder_zero_counts = self.cfg.encoder_zero_counts;
                self.next(Stage::Centre);
                Ok(IDLE)
            }
            Stage::Centre => {
                timeout(self, self.cfg.timeout_centre_s)?;
                if x.abs() <= self.cfg.centre_tolerance_m {
                    self.held += 1;
                    if self.held >= self.samples(0.1) {
                        // A quick reset of a balancing task need not wait for a
                        // fallen pendulum to stop swinging: it is lifted anyway.
                        let quick_lift = self.cfg.quick && self.cfg.in_range_rad.is_some();
                        self.next(if quick_lift { Stage::WaitInRange } else { Stage::WaitAtRest });
                    }
                    return Ok(IDLE);
                }
                self.held = 0;
                // Slowly: push only while the cart is slower than 5 cm/s.
                let push = if x_dot.abs() < 0.05 || x_dot.signum() != -x.signum() { self.cfg.probe_current_a } else { 0.0 };
                Ok(Action { command: -x.signum() * push, enable: true })
            }
            Stage::WaitAtRest => {
                timeout(self, self.cfg.timeout_rest_s)?;
                // At rest: over the hold window the angle stays within a band
                // (a differentiated noisy angle is too noisy to threshold) and
                // the cart does not move at all.
                if self.held == 0 {
                    self.start_theta = th;
                    self.start_counts = counts;
                    self.theta_moved = 0.0;
                }
                let d = wrap_angle(th - self.start_theta).abs();
                self.theta_moved = self.theta_moved.max(d);
                let _ = th_dot;
                if self.theta_moved <= self.cfg.rest_band_rad && counts == self.start_counts && x_dot.abs() <= self.cfg.rest_x_dot_m_s {
                    self.held += 1;
                } else {
                    self.held = 0;
                }
                if self.held >= self.samples(self.cfg.rest_hold_s) && self.cfg.quick {
                    self.next(Stage::Ready);
                } else if self.held >= self.samples(self.cfg.rest_hold_s) {
                    self.next(Stage::ReZero);
                    self.sum_sin = 0.0;
                    self.sum_cos = 0.0;
                }
                Ok(IDLE)
            }
            Stage::ReZero => {
                // Circular mean: the hanging angle sits on the potentiometer's +-pi seam.
                self.sum_sin += th.sin();
                self.sum_cos += th.cos();
                if self.n >= self.samples(self.cfg.rezero_s) {
                    let hanging = self.sum_sin.atan2(self.sum_cos);
                    self.calibration.angle_offset_rad += wrap_angle(hanging - PI);
                    self.convert.calibration = self.calibration;
                    self.convert.restart();
                    match self.cfg.in_range_rad {
                        Some(_) => self.next(Stage::WaitInRange),
                        None => self.next(Stage::Ready),
                    }
                }
                Ok(IDLE)
            }
            Stage::WaitInRange => {
                timeout(self, self.cfg.timeout_in_range_s)?;
                let range = self.cfg.in_range_rad.unwrap_or(0.0);
                if th.abs() <= range {
                    self.held += 1;
                } else {
                    self.held = 0;
                }
                if self.held >= self.samples(self.cfg.in_range_hold_s) {
                    self.next(Stage::Ready);
                }
                Ok(IDLE)
            }
            Stage::Ready => Ok(IDLE),
        }
    }
}

/// Runs start-up over `link`, one step per sensor frame, until `Ready`;
/// returns the calibration for the host loop. On any error the motor is
/// disabled before returning.
pub fn run(
    link: &mut Link,
    model: &Model,
    cfg: StartupConfig,
    stop: &AtomicBool,
    on_stage: &mut dyn FnMut(Stage),
) -> Result<Calibration, StartupError> {
    let coding = AmpCoding::from_model(model).map_err(StartupError::SensorFault)?;
    let mut sm = Startup::new(model, cfg).map_err(StartupError::SensorFault)?;
    let mut frames = Vec::new();
    let mut last_frame = Instant::now();
    let mut last_seq = 0u32;
    let mut stage = sm.stage;
    on_stage(stage);
    link.send(Message::Heartbeat).map_err(|e| StartupError::Link(e.to_string()))?;
    let disable = |link: &mut Link| {
        let _ = link.send(Message::Command(CommandFrame { set_point_code: 0, enable: false, sensor_seq: 0 }));
    };
    loop {
        if stop.load(Ordering::Relaxed) {
            disable(link);
            return Err(StartupError::Stopped);
        }
        frames.clear();
        link.poll(&mut frames).map_err(|e| StartupError::Link(e.to_string()))?;
        let newest = frames.iter().filter_map(|f| match f.msg {
            Message::Sensor(s) if f.seq != last_seq => Some((f.seq, s)),
            _ => None,
        });
        let mut got = false;
        for (seq, s) in newest.collect::<Vec<_>>() {
            got = true;
            last_seq = seq;
            let action = match sm.step(&s) {
                Ok(a) => a,
                Err(e) => {
                    disable(link);
                    return Err(e);
                }
            };
            let (code, _) = coding.encode(action.command);
            let msg = Message::Command(CommandFrame { set_point_code: code, enable: action.enable, sensor_seq: seq });
            link.send(msg).map_err(|e| StartupError::Link(e.to_string()))?;
            if sm.stage != stage {
                stage = sm.stage;
                on_stage(stage);
            }
            if stage == Stage::Ready {
                return Ok(sm.calibration);
            }
        }
        if got {
            last_frame = Instant::now();
        } else if last_frame.elapsed() > Duration::from_millis(500) {
            link.send(Message::Heartbeat).map_err(|e| StartupError::Link(e.to_string()))?;
            if last_frame.elapsed() > Duration::from_secs(2) {
                disable(link);
                return Err(StartupError::SensorFault("no sensor frames for 2 s".into()));
            }
        }
        std::thread::sleep(Duration::from_micros(300));
    }
}
