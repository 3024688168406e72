//! Start-up and reset: a state machine with a timeout at every stage, run
//! before a policy gets the motor.
//!
//! 1. `CheckSensors`: frames arrive, no fault latched, the ADC is not railed.
//! 2. `CheckSigns`: a short current pulse each way. The encoder must count up
//!    under a positive current, and the angle must move the way the model
//!    says a hanging pendulum moves when the cart is pushed; a reversed
//!    encoder or potentiometer stops here, before the policy runs.
//! 3. `HomePlus`, `HomeMinus` ([`Homing::Switches`]): drive slowly to each
//!    end of the travel until the rig's soft-limit switch (`SOFT_LIMIT` in
//!    the status, a switch at +-0.5 m that does not depend on the encoder)
//!    trips, and note the encoder count at each edge. Their midpoint is the
//!    encoder zero; their distance must be the switches' (an encoder of the
//!    wrong scale, or a misplaced switch, stops here). On the report's rig
//!    the switch cuts all input to the motor, so the cart cannot drive back
//!    by itself: the stage waits (and says so) until a person pushes it
//!    back inside. A rig whose switch only blocks outward motion drives back
//!    on its own. With [`Homing::Configured`] the zero is taken as given.
//! 4. `Centre`: drive slowly towards x = 0 until within tolerance.
//! 5. `WaitAtRest`: the pendulum hangs still and the cart stands for a while.
//! 6. `ReZero`: the mean hanging angle becomes the potentiometer offset.
//! 7. `WaitInRange` (balancing tasks): a person brings the pendulum up; it
//!    must stay within the policy's range for a while. Then `Ready`.
//!
//! A quick reset between episodes (`StartupConfig::quick`) keeps the
//! calibration (homing runs once): sensors, centre, then `WaitInRange` (balancing) or
//! `WaitAtRest` (swing-up).
//!
//! The machine is pure logic ([`Startup::step`] per sensor frame);
//! `run_startup` ([`crate::startup::drive`]) drives it over a link.

use std::f64::consts::PI;

use env_core::sensors::wrap_angle;
use env_core::Model;

use crate::check::above;
use crate::convert::{Calibration, RawToObservation, FULL_SCALE_CODE};
use crate::error::{Error, StartupError};
use crate::link::frames::{status, FaultCode, SensorFrame};
use crate::stage::Stage;
use crate::startup::config::{Homing, StartupConfig};

/// What the machine asks of the amplifier this period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Action {
    /// Amplifier command, A or V.
    pub command: f64,
    pub enable: bool,
}

/// Frames the slow speed is measured over (0.1 s at 200 Hz).
const SPEED_WINDOW: usize = 21;

const IDLE: Action = Action { command: 0.0, enable: false };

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
    /// Homing: the switch has been seen open in this stage (an edge counts
    /// only after it), and the count at the + edge.
    switch_clear: bool,
    plus_edge_counts: i64,
    soft_limit_m: f64,
    /// Small-swing period of the hanging pendulum, s.
    swing_period_s: f64,
    /// Sums of the angle over the first and the last swing period of the rest window.
    period_sums: [f64; 2],
    /// The last `SPEED_WINDOW` encoder counts, for [`Self::slow_x_dot`].
    recent_counts: std::collections::VecDeque<i64>,
    pub calibration: Calibration,
    convert: RawToObservation,
    /// The probe push in the amplifier's unit (A or V).
    probe: f64,
}

/// The probe push as an amplifier command: amperes under current drive,
/// the configured volts under voltage drive (or a clear refusal), checked
/// against the amplifier's limit.
fn probe_command(model: &Model, cfg: &StartupConfig) -> crate::error::Result<f64> {
    let limit = model.amp.limit;
    match model.actuation {
        env_core::Actuation::Current => above("probe_current_a", cfg.probe_current_a, 0.0, limit, "A (the amplifier limit)"),
        env_core::Actuation::Voltage => match cfg.probe_voltage_v {
            Some(v) => above("probe_voltage_v", v, 0.0, limit, "V (the amplifier limit)"),
            None => Err(Error::config(
                "probe_voltage_v",
                format!(
                    "start-up under voltage drive needs the probe push in volts (probe_current_a = {} A is a current); \
                     give probe_voltage_v in (0, {limit}] V, or run start-up with a current-drive profile",
                    cfg.probe_current_a
                ),
            )),
        },
        other => Err(Error::Unsupported(format!("start-up: actuation {other:?}: the rig takes current or voltage commands"))),
    }
}

impl Startup {
    pub fn new(model: &Model, cfg: StartupConfig) -> crate::error::Result<Startup> {
        // Ask the model which way theta goes: hanging, at rest, cart pushed +x.
        let (_, th_dd) = model.body.accelerations(PI, 0.0, 1.0);
        let calibration = Calibration { encoder_zero_counts: cfg.encoder_zero_counts, angle_offset_rad: cfg.angle_offset_rad };
        if cfg.homing == Homing::Switches && !cfg.quick && !model.soft_limit_m.is_finite() {
            return Err(Error::config(
                "homing",
                "\"switches\" needs the profile's soft_limit effect (the switches it homes to); \
                 use homing \"configured\" on a rig without them",
            ));
        }
        if !(cfg.slow_speed_m_s > 0.0 && cfg.slow_speed_m_s <= 0.5) {
            return Err(Error::config("slow_speed_m_s", format!("must be in (0, 0.5] m/s, got {}", cfg.slow_speed_m_s)));
        }
        let probe = probe_command(model, &cfg)?;
        Ok(Startup {
            switch_clear: false,
            plus_edge_counts: 0,
            soft_limit_m: model.soft_limit_m,
            swing_period_s: model.body.hanging_period_s(),
            recent_counts: Default::default(),
            period_sums: [0.0; 2],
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
            probe,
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

    /// Frames in `periods` whole swing periods of the hanging pendulum.
    fn swing_samples(&self, periods: u32) -> u64 {
        self.samples(periods as f64 * self.swing_period_s)
    }

    fn samples(&self, s: f64) -> u64 {
        (s / self.period_s).round().max(1.0) as u64
    }

    /// The cart's speed over the last `SPEED_WINDOW` frames, m/s. At slow
    /// speeds the one-period difference of the encoder jumps between 0 and
    /// one count per period (6.5 cm/s on the report's rig): too coarse to
    /// hold a speed with.
    fn slow_x_dot(&self) -> f64 {
        match (self.recent_counts.front(), self.recent_counts.back()) {
            (Some(a), Some(b)) if self.recent_counts.len() > 1 => {
                (b - a) as f64 * self.convert.sensors.encoder_m_per_count / ((self.recent_counts.len() - 1) as f64 * self.period_s)
            }
            _ => 0.0,
        }
    }

    /// A slow push towards `direction` (+1 or -1): the probe current while
    /// the cart is slower than `slow_speed_m_s` (or moving the wrong way),
    /// else nothing. Rail friction keeps the speed near the limit.
    fn slow_push(&self, direction: f64) -> Action {
        let x_dot = self.slow_x_dot();
        let push = x_dot.abs() < self.cfg.slow_speed_m_s || x_dot.signum() != direction;
        Action { command: if push { direction * self.probe } else { 0.0 }, enable: true }
    }

    /// One homing frame: push towards the stage's switch; the first frame
    /// with the switch closed, after it was seen open, is the edge.
    fn home(&mut self, f: &SensorFrame, counts: i64) -> Result<Action, StartupError> {
        let plus = self.stage == Stage::HomePlus;
        let direction = if plus { 1.0 } else { -1.0 };
        let closed = f.status & status::SOFT_LIMIT != 0;
        let span_counts = 2.0 * self.soft_limit_m / self.convert.sensors.encoder_m_per_count;
        // Going -, the + switch is still closed at first; only an edge at
        // least half the span away is the - one.
        let far_enough = plus || (self.plus_edge_counts - counts) as f64 > 0.5 * span_counts;
        if !closed {
            self.switch_clear = true;
        } else if self.switch_clear && far_enough {
            self.switch_clear = false;
            if plus {
                self.plus_edge_counts = counts;
                self.next(Stage::HomeMinus);
                return Ok(self.slow_push(-1.0));
            }
            return self.finish_homing(counts);
        }
        Ok(self.slow_push(direction))
    }

    /// Both edges found: the zero is their midpoint, and their distance
    /// must be the switches'.
    fn finish_homing(&mut self, minus_edge_counts: i64) -> Result<Action, StartupError> {
        let m_per_count = self.convert.sensors.encoder_m_per_count;
        let measured_m = (self.plus_edge_counts - minus_edge_counts) as f64 * m_per_count;
        let expected_m = 2.0 * self.soft_limit_m;
        if (measured_m - expected_m).abs() > self.cfg.home_span_tolerance_m {
            return Err(StartupError::HomingSpan { measured_m, expected_m });
        }
        self.calibration.encoder_zero_counts = ((self.plus_edge_counts + minus_edge_counts) as f64 / 2.0).round() as i64;
        self.convert.calibration = self.calibration;
        self.convert.restart();
        self.next(Stage::Centre);
        Ok(IDLE)
    }

    /// Whether the pendulum has hung at rest and the cart stood for the
    /// last `hold` frames. Over the window the angle stays within a band
    /// (a differentiated noisy angle is too noisy to threshold), and the
    /// mean angles over its first and last swing period agree: a small
    /// swing averages out over a whole period, but a heavily damped
    /// pendulum still creeping towards its rest angle fits the band and
    /// would bias the re-zero. The cart does not move at all.
    fn at_rest(&mut self, th: f64, counts: i64, x_dot: f64, hold: u64) -> bool {
        if self.held == 0 {
            self.start_theta = th;
            self.start_counts = counts;
            self.theta_moved = 0.0;
            self.period_sums = [0.0; 2];
        }
        let d = wrap_angle(th - self.start_theta);
        self.theta_moved = self.theta_moved.max(d.abs());
        let standing = counts == self.start_counts && x_dot.abs() <= self.cfg.rest_x_dot_m_s;
        if self.theta_moved > self.cfg.rest_band_rad || !standing {
            self.held = 0;
            return false;
        }
        let period = self.swing_samples(1);
        if self.held < period {
            self.period_sums[0] += d;
        } else if self.held >= hold - period {
            self.period_sums[1] += d;
        }
        self.held += 1;
        if self.held < hold {
            return false;
        }
        let drift = (self.period_sums[1] - self.period_sums[0]) / period as f64;
        if drift.abs() > self.cfg.rest_drift_rad {
            self.held = 0;
            return false;
        }
        true
    }

    /// One sensor frame in, one action out; `Err` ends start-up (zero the motor).
    /// Each stage has its own method below, in the order start-up runs them.
    pub fn step(&mut self, f: &SensorFrame) -> Result<Action, StartupError> {
        self.n += 1;
        let obs = self.convert.observe(f.encoder_counts as i64, f.adc_angle_code as i64, 1);
        let counts = f.encoder_counts as i64;
        if self.recent_counts.len() == SPEED_WINDOW {
            self.recent_counts.pop_front();
        }
        self.recent_counts.push_back(counts);
        self.check_timeout()?;
        let (x, x_dot, th) = (obs[0], obs[1], obs[2]);
        match self.stage {
            Stage::CheckSensors => self.check_sensors(f, counts, th),
            Stage::CheckSigns => self.check_signs(f, counts, th),
            Stage::HomePlus | Stage::HomeMinus => self.home(f, counts),
            Stage::Centre => Ok(self.centre(x)),
            Stage::WaitAtRest => Ok(self.wait_at_rest(th, counts, x_dot)),
            Stage::ReZero => Ok(self.re_zero(th)),
            Stage::WaitInRange => Ok(self.wait_in_range(th)),
            Stage::Ready => Ok(IDLE),
        }
    }

    /// The stage's time limit, if it has one (re-zeroing has a fixed length).
    fn stage_timeout_s(&self) -> Option<f64> {
        let c = &self.cfg;
        match self.stage {
            Stage::CheckSensors => Some(c.timeout_check_s),
            Stage::CheckSigns => Some(c.timeout_signs_s),
            Stage::HomePlus | Stage::HomeMinus => Some(c.timeout_home_s),
            Stage::Centre => Some(c.timeout_centre_s),
            Stage::WaitAtRest => Some(c.timeout_rest_s),
            Stage::WaitInRange => Some(c.timeout_in_range_s),
            Stage::ReZero | Stage::Ready => None,
        }
    }

    fn check_timeout(&self) -> Result<(), StartupError> {
        match self.stage_timeout_s() {
            Some(limit) if self.secs(self.n) > limit => Err(StartupError::Timeout { stage: self.stage, seconds: limit }),
            _ => Ok(()),
        }
    }

    /// Ten clean frames: no fault but the watchdog's (the rig was idle), no
    /// railed ADC.
    fn check_sensors(&mut self, f: &SensorFrame, counts: i64, th: f64) -> Result<Action, StartupError> {
        if f.status & status::FAULT != 0 && f.fault != FaultCode::Watchdog {
            return Err(StartupError::SensorFault(format!("rig reports fault {:?}", f.fault)));
        }
        if f.adc_angle_code.unsigned_abs() >= FULL_SCALE_CODE as u32 {
            return Err(StartupError::SensorFault(format!("ADC railed at code {}", f.adc_angle_code)));
        }
        self.held += 1;
        if self.held >= 10 {
            self.next(if self.cfg.quick { Stage::Centre } else { Stage::CheckSigns });
            self.start_counts = counts;
            self.start_theta = th;
            self.theta_moved = 0.0;
        }
        Ok(IDLE)
    }

    /// A probe pulse towards +x and the same pulse back: the encoder must
    /// count up, and the pendulum must swing the way the model says.
    fn check_signs(&mut self, f: &SensorFrame, counts: i64, th: f64) -> Result<Action, StartupError> {
        let pulse = self.samples(self.cfg.probe_s);
        if self.n == 1 && f.status & status::SOFT_LIMIT != 0 {
            return Err(StartupError::BeyondSwitch);
        }
        let d_th = wrap_angle(th - self.start_theta);
        if self.n <= pulse {
            // Track the largest angle excursion while pushing +x.
            if d_th.abs() > self.theta_moved.abs() {
                self.theta_moved = d_th;
            }
            return Ok(Action { command: self.probe, enable: true });
        }
        if self.n == pulse + 1 {
            self.judge_signs(counts - self.start_counts)?;
        }
        if self.n <= 2 * pulse {
            // The same pulse back, to stop the cart where it started.
            return Ok(Action { command: -self.probe, enable: true });
        }
        self.next(match self.cfg.homing {
            Homing::Switches => Stage::HomePlus,
            Homing::Configured => Stage::Centre,
        });
        Ok(IDLE)
    }

    /// After the +x pulse: did the cart move, forwards, and did the angle
    /// move the expected way?
    fn judge_signs(&self, moved_counts: i64) -> Result<(), StartupError> {
        if moved_counts.abs() < 3 {
            return Err(StartupError::NoMotion { counts: moved_counts });
        }
        if moved_counts < 0 {
            return Err(StartupError::EncoderReversed { counts: moved_counts });
        }
        if self.theta_moved.abs() < 0.002 || self.theta_moved.signum() != self.expected_theta_sign {
            return Err(StartupError::PotentiometerReversed { delta_rad: self.theta_moved });
        }
        Ok(())
    }

    /// Slow pushes towards x = 0 until the cart has stood within the
    /// tolerance for 0.1 s.
    fn centre(&mut self, x: f64) -> Action {
        if x.abs() > self.cfg.centre_tolerance_m {
            self.held = 0;
            return self.slow_push(-x.signum());
        }
        self.held += 1;
        if self.held >= self.samples(0.1) {
            // A quick reset of a balancing task need not wait for a
            // fallen pendulum to stop swinging: it is lifted anyway.
            let quick_lift = self.cfg.quick && self.cfg.in_range_rad.is_some();
            self.next(if quick_lift { Stage::WaitInRange } else { Stage::WaitAtRest });
        }
        IDLE
    }

    /// Waits for the pendulum to hang still ([`Self::at_rest`]).
    fn wait_at_rest(&mut self, th: f64, counts: i64, x_dot: f64) -> Action {
        let hold = self.swing_samples(self.cfg.rest_hold_periods.max(2));
        if !self.at_rest(th, counts, x_dot, hold) {
            return IDLE;
        }
        if self.cfg.quick {
            self.next(Stage::Ready);
        } else {
            self.next(Stage::ReZero);
            self.sum_sin = 0.0;
            self.sum_cos = 0.0;
        }
        IDLE
    }

    /// Averages the hanging angle over whole swing periods and moves the
    /// potentiometer offset so that it reads pi.
    fn re_zero(&mut self, th: f64) -> Action {
        // Circular mean: the hanging angle sits on the potentiometer's +-pi seam.
        self.sum_sin += th.sin();
        self.sum_cos += th.cos();
        if self.n >= self.swing_samples(self.cfg.rezero_periods.max(1)) {
            let hanging = self.sum_sin.atan2(self.sum_cos);
            self.calibration.angle_offset_rad += wrap_angle(hanging - PI);
            self.convert.calibration = self.calibration;
            self.convert.restart();
            match self.cfg.in_range_rad {
                Some(_) => self.next(Stage::WaitInRange),
                None => self.next(Stage::Ready),
            }
        }
        IDLE
    }

    /// Waits for a person to lift the pendulum into the task's range and
    /// hold it there.
    fn wait_in_range(&mut self, th: f64) -> Action {
        let range = self.cfg.in_range_rad.unwrap_or(0.0);
        if th.abs() <= range {
            self.held += 1;
        } else {
            self.held = 0;
        }
        if self.held >= self.samples(self.cfg.in_range_hold_s) {
            self.next(Stage::Ready);
        }
        IDLE
    }
}
