//! One episode on the rig's side: every period it latches the newest
//! command, applies the watchdog, steps the simulator, samples the sensors
//! and sends one sensor frame, with the fault plan's losses, delays and
//! damage. The simulator's step stands for the period that just ended, so
//! the profile's one-sample command delay is the latch: a command answering
//! frame k is latched at tick k+1 and drives the motor until k+2.

use std::time::Duration;

use env_core::{Batch, Model};

use crate::convert::AmpCoding;
use crate::error::{Error, Result};
use crate::link::framed::Link;
use crate::link::frames::{status, FaultCode, Frame, Message, SensorFrame};
use crate::link::guard::Rejected;
use crate::link::protocol::is_older;
use super::assistant::Assistant;
use super::config::{FaultPlan, VirtualRigConfig};
use super::dice::Dice;

/// What happened on the rig side of one episode, with the true states.
#[derive(Debug, Clone, Default)]
pub struct EpisodeRecord {
    pub ticks: u64,
    pub commands_received: u64,
    pub bad_frames_received: u64,
    /// Ticks at which the watchdog held the output at zero.
    pub watchdog_ticks: u64,
    /// Times this machine stalled for more than a period (simulated time paused).
    pub stalls: u64,
    /// True state `[x, x_dot, theta, theta_dot]` at every tick.
    pub true_state: Vec<[f64; 4]>,
    /// The command handed to the simulator at every tick (0 when cut).
    pub latched_command: Vec<f64>,
    /// Sequence number of the command frame latched at every tick (0: none).
    pub latched_seq: Vec<u32>,
    /// Ticks at which a person's hands set the state (the lift, the
    /// assistant), with the state they set: with the latched commands, what
    /// replays the episode exactly.
    pub hands: Vec<(u64, [f64; 4])>,
    /// What the rig's guard turned away by the episode's end (since the
    /// rig started).
    pub rejected: Rejected,
}

/// A link that failed under the rig: the episode cannot go on.
pub(crate) fn link_err(e: std::io::Error) -> Error {
    Error::Link(e.to_string())
}

/// One episode: from the host's first frame until the host has been quiet
/// for a second, the link was cut, or the episode limit.
pub(crate) struct Episode {
    batch: Batch,
    model: Model,
    dice: Dice,
    pub(crate) rec: EpisodeRecord,
    /// Time of tick 0 (moved on when this machine stalls).
    t0: Duration,
    /// The next tick.
    k: u64,
    /// Latched command: (set-point code, enable, command seq).
    latched: (i32, bool, u32),
    last_command_tick: Option<u64>,
    outbox: Vec<(Duration, Vec<u8>)>,
    spiked: bool,
    lifted: bool,
    assist: Assistant,
    frames: Vec<Frame>,
}

impl Episode {
    /// Episode `index` (from 0) of the virtual rig, on its own draw of the profile.
    pub(crate) fn new(config: &VirtualRigConfig, index: u64, now: Duration) -> Result<Episode> {
        let batch = config.episode_batch(index)?;
        let seed = config.episode_seed(index);
        let model = batch.slot(0).model;
        Ok(Episode {
            batch,
            model,
            dice: Dice(config.faults.seed.rotate_left(32) ^ seed),
            rec: EpisodeRecord::default(),
            t0: now,
            k: 0,
            latched: (0, false, 0),
            last_command_tick: None,
            outbox: Vec::new(),
            spiked: false,
            lifted: false,
            assist: Assistant::default(),
            frames: Vec::new(),
        })
    }

    fn period(&self) -> Duration {
        Duration::from_secs_f64(self.model.period_s)
    }

    /// When this episode must run next: a delayed frame's release, or its tick.
    pub(crate) fn next_wake_at(&self) -> Duration {
        let tick = self.tick_at();
        self.outbox.iter().map(|(t, _)| *t).min().filter(|r| *r < tick).unwrap_or(tick)
    }

    pub(crate) fn tick_at(&self) -> Duration {
        self.t0 + self.period() * self.k as u32
    }

    /// Sends the delayed frames that are due.
    pub(crate) fn release_due(&mut self, now: Duration, link: &mut Link) {
        let mut i = 0;
        while i < self.outbox.len() {
            if self.outbox[i].0 <= now {
                let (_, b) = self.outbox.remove(i);
                let _ = link.send_raw(&b);
            } else {
                i += 1;
            }
        }
    }

    /// Tick `k`: read the commands, latch, watchdog, step the physics,
    /// sample and send. Returns whether the episode is over.
    pub(crate) fn tick(&mut self, now: Duration, link: &mut Link, coding: &AmpCoding, config: &VirtualRigConfig) -> Result<bool> {
        if now > self.tick_at() + self.period() {
            // This machine stalled for more than a period: let simulated time
            // stand still too, rather than step through the stall in a burst
            // (a virtual rig's physics only runs when it is computed).
            self.t0 = now.saturating_sub(self.period() * self.k as u32);
            self.rec.stalls += 1;
        }
        let k = self.k;
        self.k += 1;
        let now_s = k as f64 * self.model.period_s;
        let f = &config.faults;
        let disconnected = at(f.disconnect_at_s, now_s);
        if !disconnected {
            self.read_commands(k, link, f.loss_probability)?;
        }
        let watchdog = self.watchdog(k, config.watchdog_periods);
        let u = if self.latched.1 { coding.decode(self.latched.0) } else { 0.0 };
        if k > 0 {
            self.batch.step(&[u])?;
        }
        if self.hands(now_s, f)? {
            self.rec.hands.push((k, self.batch.state(0).to_array()));
        }
        let state = self.batch.state(0);
        self.rec.true_state.push(state.to_array());
        self.rec.latched_command.push(u);
        self.rec.latched_seq.push(self.latched.2);
        self.rec.ticks = k + 1;
        let sensor = self.sample(now_s, watchdog, coding, config);
        if !disconnected {
            self.send_sample(k, now, now_s, sensor, link, f)?;
        }
        let quiet_limit = (1.0 / self.model.period_s) as u64;
        let host_quiet = match self.last_command_tick {
            Some(t) => k - t > quiet_limit,
            None => k > 2 * quiet_limit,
        };
        Ok(host_quiet || now_s >= config.max_episode_s)
    }

    /// Everything that came in during the last period; the newest command is latched.
    fn read_commands(&mut self, k: u64, link: &mut Link, loss: f64) -> Result<()> {
        self.frames.clear();
        let bad_before = link.decoder.bad_frames;
        link.poll(&mut self.frames).map_err(link_err)?;
        self.rec.bad_frames_received += link.decoder.bad_frames - bad_before;
        let mut newest: Option<(i32, bool, u32)> = None;
        for fr in &self.frames {
            if let Message::Command(c) = fr.msg {
                if loss > 0.0 && self.dice.next_f64() < loss {
                    continue;
                }
                self.rec.commands_received += 1;
                self.last_command_tick = Some(k);
                // The newest by sequence number, not by arrival: a link that
                // reorders must not let an older enabling command overtake
                // the stop that followed it (found by the simulation harness).
                let against = newest.map_or(self.latched.2, |n| n.2);
                if !is_older(fr.seq, against) {
                    newest = Some((c.set_point_code, c.enable, fr.seq));
                }
            }
        }
        if let Some(c) = newest {
            self.latched = c;
        }
        Ok(())
    }

    /// No command for `periods` periods zeroes the output.
    fn watchdog(&mut self, k: u64, periods: u64) -> bool {
        let watchdog = match self.last_command_tick {
            Some(t) => k - t >= periods,
            None => k >= periods,
        };
        if watchdog {
            self.latched = (0, false, self.latched.2);
            self.rec.watchdog_ticks += 1;
        }
        watchdog
    }

    /// A person's hands: the scheduled lift, and the assistant. Returns
    /// whether they set the state.
    fn hands(&mut self, now_s: f64, f: &FaultPlan) -> Result<bool> {
        let mut moved = false;
        if at(f.lift_at_s, now_s) && !self.lifted {
            self.lifted = true;
            let mut s = self.batch.state(0);
            s.theta_rad = 0.0;
            s.theta_dot_rad_s = 0.0;
            self.batch.set_state(0, s)?;
            moved = true;
        }
        if let Some(after_s) = f.assist_after_s {
            moved |= self.assist.step(&mut self.batch, &self.model, self.latched.1, after_s)?;
        }
        Ok(moved)
    }

    /// The sensor frame of this tick, with the scheduled spike.
    fn sample(&mut self, now_s: f64, watchdog: bool, coding: &AmpCoding, config: &VirtualRigConfig) -> SensorFrame {
        let f = &config.faults;
        let sensors = self.model.sensors;
        let state = self.batch.state(0);
        let obs = self.batch.observation(0);
        let mut adc = sensors.angle_to_adc_code(obs[2]);
        if at(f.spike_at_s, now_s) && !self.spiked {
            self.spiked = true;
            adc += (f.spike_rad / (sensors.adc_lsb_v * sensors.pot_rad_per_v)).round() as i64;
        }
        let soft = !self.model.motor_enabled(state.x_m);
        let mut st = status::SIMULATED;
        if self.latched.1 {
            st |= status::ENABLED;
        }
        if watchdog {
            st |= status::WATCHDOG | status::FAULT;
        }
        if soft {
            st |= status::SOFT_LIMIT;
        }
        if state.x_m.abs() >= self.model.rail_half_length_m {
            st |= status::RAIL_END;
        }
        let fault = if watchdog {
            FaultCode::Watchdog
        } else if soft {
            FaultCode::SoftLimit
        } else {
            FaultCode::None
        };
        SensorFrame {
            encoder_counts: (sensors.position_to_counts(obs[0]) + config.encoder_offset_counts) as i32,
            adc_angle_code: adc as i32,
            amp_readback_code: coding.encode(self.batch.slot(0).applied).0,
            latched_set_point_code: if self.latched.1 { self.latched.0 } else { 0 },
            command_seq: self.latched.2,
            status: st,
            fault,
        }
    }

    /// Sends the sample, or loses, damages or delays it as the plan says.
    fn send_sample(&mut self, k: u64, now: Duration, now_s: f64, sensor: SensorFrame, link: &mut Link, f: &FaultPlan) -> Result<()> {
        let silent = at(f.silence_at_s, now_s);
        let lost = f.loss_probability > 0.0 && self.dice.next_f64() < f.loss_probability;
        if silent || lost {
            return Ok(());
        }
        let frame = Frame { seq: (k + 1) as u32, time_us: (now_s * 1e6).round() as u64, msg: Message::Sensor(sensor) };
        let mut bytes = link.seal(&frame).as_slice().to_vec();
        if at(f.malformed_at_s, now_s) {
            let i = (self.dice.next_f64() * bytes.len() as f64) as usize % bytes.len();
            bytes[i] ^= 0x40;
        }
        let extra = f.delay_s + f.jitter_s * self.dice.next_f64();
        if extra > 0.0 {
            self.outbox.push((now + Duration::from_secs_f64(extra), bytes));
            Ok(())
        } else {
            link.send_raw(&bytes).map_err(link_err)
        }
    }
}

/// Whether the scheduled time `t` has come at `now_s`.
fn at(t: Option<f64>, now_s: f64) -> bool {
    t.is_some_and(|t| now_s >= t)
}
