//! The virtual rig: the env-core simulator served behind the wire protocol,
//! in real time, with the rig-side watchdog and fault injection.
//!
//! It behaves as the rig's I/O bridge is specified to (docs/rig-protocol.md):
//! every period it latches the newest command, samples the sensors and sends
//! one sensor frame. The simulator's step stands for the period that just
//! ended, so the profile's one-sample command delay is the latch: a command
//! answering frame k is latched at tick k+1 and drives the motor until k+2.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use env_core::{Batch, Profile, Scenario};

use crate::convert::AmpCoding;
use crate::protocol::{self, status, FaultCode, Frame, Message, SensorFrame};
use crate::timing::sleep_until;
use crate::transport::{Link, Transport};

/// Faults the virtual rig injects on purpose. Times are seconds since the
/// episode started (the host's first heartbeat).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    /// Probability of dropping each outgoing sensor frame and each incoming command.
    pub loss_probability: f64,
    /// Extra delay of every outgoing sensor frame, s.
    pub delay_s: f64,
    /// Uniform random extra delay in [0, jitter_s] on top, s.
    pub jitter_s: f64,
    /// Add `spike_rad` to the angle reading of the one sample at this time.
    pub spike_at_s: Option<f64>,
    pub spike_rad: f64,
    /// From this time on the link is gone: nothing is sent or read (the
    /// simulation runs on, and the watchdog zeroes the motor).
    pub disconnect_at_s: Option<f64>,
    /// From this time on no sensor frames are sent; commands are still read.
    pub silence_at_s: Option<f64>,
    /// From this time on every outgoing frame is damaged (one byte flipped).
    pub malformed_at_s: Option<f64>,
    /// At this time the pendulum is put upright at rest (a person lifting it
    /// into the policy's range, for the start-up sequence).
    pub lift_at_s: Option<f64>,
    /// A helper at the rig between runs: whenever the motor has been
    /// disabled for this long with the pendulum not upright, it is put
    /// upright at rest (as a person does before the next balancing
    /// episode); a cart stranded beyond the soft limit for
    /// [`ASSIST_PUSH_AFTER_S`] is pushed back 5 cm inside it (homing and
    /// centring need that on a rig whose switch cuts the motor). Keep it
    /// longer than a full start-up's rest and re-zero, which need the
    /// pendulum hanging: four swing periods, about 6 s on the report's rig,
    /// plus the time a swing takes to die down.
    pub assist_after_s: Option<f64>,
    pub seed: u64,
}

#[derive(Debug, Clone)]
pub struct VirtualRigConfig {
    pub profile: Profile,
    pub scenario: Scenario,
    pub seed: u64,
    /// The episode ends (and the rig waits for a new host) after this long.
    pub max_episode_s: f64,
    /// Periods without a command before the watchdog zeroes the output.
    pub watchdog_periods: u64,
    /// Encoder count at the track centre (a real encoder counts from wherever it powered up).
    pub encoder_offset_counts: i64,
    pub faults: FaultPlan,
    /// Episodes to serve before returning (None: until stopped).
    pub max_episodes: Option<u32>,
    /// Give up waiting for a host after this long (None: wait forever).
    pub idle_timeout_s: Option<f64>,
    /// SCHED_FIFO priority of the rig thread (0: normal scheduling).
    pub realtime_priority: i32,
}

impl VirtualRigConfig {
    pub fn new(profile: Profile) -> Self {
        VirtualRigConfig {
            profile,
            scenario: Scenario::default(),
            seed: 0,
            max_episode_s: 3600.0,
            watchdog_periods: 3,
            encoder_offset_counts: 0,
            faults: FaultPlan::default(),
            max_episodes: None,
            idle_timeout_s: None,
            realtime_priority: 70,
        }
    }
}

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
}

/// A tiny deterministic generator for fault injection (splitmix64).
struct Dice(u64);

impl Dice {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Serves the simulator on `transport` until `stop` is set, the episode
/// limit is reached, or no host came within the idle timeout.
pub fn serve(config: &VirtualRigConfig, transport: Box<dyn Transport>, stop: Arc<AtomicBool>) -> Result<Vec<EpisodeRecord>, String> {
    let probe = Batch::new(config.profile.clone(), config.scenario.clone(), 1, config.seed).map_err(|e| e.to_string())?;
    let model = probe.slot(0).model;
    if model.amp.command_delay_samples < 1 {
        return Err("the virtual rig needs the profile's `delay` effect with command_delay_samples >= 1: \
                    the rig latches a command at the tick after it arrives"
            .into());
    }
    crate::convert::RawToObservation::new(&model, Default::default())?;
    let coding = AmpCoding::from_model(&model)?;
    if config.realtime_priority > 0 {
        if let Err(e) = crate::timing::make_realtime(config.realtime_priority) {
            eprintln!("warning: {e}");
        }
    }
    let mut link = Link::new(transport);
    let mut episodes = Vec::new();
    let idle_since = Instant::now();
    let mut frames = Vec::new();
    while !stop.load(Ordering::Relaxed) {
        if config.max_episodes.is_some_and(|m| episodes.len() as u32 >= m) {
            break;
        }
        // Wait for a host: any valid frame starts an episode.
        frames.clear();
        link.poll(&mut frames).map_err(|e| e.to_string())?;
        if frames.is_empty() {
            if config.idle_timeout_s.is_some_and(|t| idle_since.elapsed().as_secs_f64() > t && episodes.is_empty()) {
                break;
            }
            std::thread::sleep(Duration::from_micros(500));
            continue;
        }
        let seed = config.seed.wrapping_add(episodes.len() as u64);
        let rec = run_episode(config, &mut link, &coding, seed, &stop)?;
        episodes.push(rec);
    }
    Ok(episodes)
}

/// One episode: from the host's first frame until the host has been quiet
/// for a second, the link was cut, or the episode limit.
fn run_episode(
    config: &VirtualRigConfig,
    link: &mut Link,
    coding: &AmpCoding,
    seed: u64,
    stop: &AtomicBool,
) -> Result<EpisodeRecord, String> {
    let mut batch = Batch::new(config.profile.clone(), config.scenario.clone(), 1, seed).map_err(|e| e.to_string())?;
    let model = batch.slot(0).model;
    let sensors = model.sensors;
    let period = Duration::from_secs_f64(model.period_s);
    let f = &config.faults;
    let mut dice = Dice(f.seed ^ seed);
    let mut rec = EpisodeRecord::default();
    let t0 = Instant::now();
    let at = |t: Option<f64>, now_s: f64| t.is_some_and(|t| now_s >= t);
    // Latched command: (set-point code, enable, command seq).
    let mut latched: (i32, bool, u32) = (0, false, 0);
    let mut newest: Option<(i32, bool, u32)> = None;
    let mut last_command_tick: Option<u64> = None;
    let mut outbox: Vec<(Instant, Vec<u8>)> = Vec::new();
    let mut frames = Vec::new();
    let mut spiked = false;
    let mut lifted = false;
    let mut assist = Assistant::default();
    let quiet_limit = (1.0 / model.period_s) as u64;
    let mut t0 = t0;
    for k in 0u64.. {
        let mut tick_at = t0 + period * k as u32;
        if Instant::now() > tick_at + period {
            // This machine stalled for more than a period: let simulated time
            // stand still too, rather than step through the stall in a burst
            // (a virtual rig's physics only runs when it is computed).
            t0 = Instant::now() - period * k as u32;
            tick_at = t0 + period * k as u32;
            rec.stalls += 1;
        }
        // Send delayed frames as they fall due, until the tick.
        loop {
            let next_release = outbox.iter().map(|(t, _)| *t).min();
            match next_release {
                Some(r) if r < tick_at => {
                    sleep_until(r);
                    let due: Vec<_> = outbox.iter().filter(|(t, _)| *t <= Instant::now()).map(|(_, b)| b.clone()).collect();
                    outbox.retain(|(t, _)| *t > Instant::now());
                    for b in due {
                        let _ = link.send_raw(&b);
                    }
                }
                _ => break,
            }
        }
        sleep_until(tick_at);
        let now_s = k as f64 * model.period_s;
        let disconnected = at(f.disconnect_at_s, now_s);
        // Read everything that came in during the last period.
        if !disconnected {
            frames.clear();
            let bad_before = link.decoder.bad_frames;
            link.poll(&mut frames).map_err(|e| e.to_string())?;
            rec.bad_frames_received += link.decoder.bad_frames - bad_before;
            for fr in &frames {
                if let Message::Command(c) = fr.msg {
                    if f.loss_probability > 0.0 && dice.next_f64() < f.loss_probability {
                        continue;
                    }
                    rec.commands_received += 1;
                    newest = Some((c.set_point_code, c.enable, fr.seq));
                    last_command_tick = Some(k);
                }
            }
        }
        if let Some(c) = newest.take() {
            latched = c;
        }
        // Watchdog: no command for `watchdog_periods` periods zeroes the output.
        let watchdog = match last_command_tick {
            Some(t) => k - t >= config.watchdog_periods,
            None => k >= config.watchdog_periods,
        };
        if watchdog {
            latched = (0, false, latched.2);
            rec.watchdog_ticks += 1;
        }
        let u = if latched.1 { coding.decode(latched.0) } else { 0.0 };
        if k > 0 {
            batch.step(&[u]).map_err(|e| e.to_string())?;
        }
        if at(f.lift_at_s, now_s) && !lifted {
            lifted = true;
            let mut s = batch.state(0);
            s.theta_rad = 0.0;
            s.theta_dot_rad_s = 0.0;
            batch.set_state(0, s).map_err(|e| e.to_string())?;
        }
        if let Some(after_s) = f.assist_after_s {
            assist.step(&mut batch, &model, latched.1, after_s)?;
        }
        let state = batch.state(0);
        rec.true_state.push(state.to_array());
        rec.latched_command.push(u);
        rec.latched_seq.push(latched.2);
        rec.ticks = k + 1;
        let obs = batch.observation(0);
        let mut adc = sensors.angle_to_adc_code(obs[2]);
        if at(f.spike_at_s, now_s) && !spiked {
            spiked = true;
            adc += (f.spike_rad / (sensors.adc_lsb_v * sensors.pot_rad_per_v)).round() as i64;
        }
        let soft = !model.motor_enabled(state.x_m);
        let mut st = status::SIMULATED;
        if latched.1 {
            st |= status::ENABLED;
        }
        if watchdog {
            st |= status::WATCHDOG | status::FAULT;
        }
        if soft {
            st |= status::SOFT_LIMIT;
        }
        if state.x_m.abs() >= model.rail_half_length_m {
            st |= status::RAIL_END;
        }
        let fault = if watchdog {
            FaultCode::Watchdog
        } else if soft {
            FaultCode::SoftLimit
        } else {
            FaultCode::None
        };
        let sensor = SensorFrame {
            encoder_counts: (sensors.position_to_counts(obs[0]) + config.encoder_offset_counts) as i32,
            adc_angle_code: adc as i32,
            amp_readback_code: coding.encode(batch.slot(0).applied).0,
            latched_set_point_code: if latched.1 { latched.0 } else { 0 },
            command_seq: latched.2,
            status: st,
            fault,
        };
        let silent = at(f.silence_at_s, now_s);
        let lost = f.loss_probability > 0.0 && dice.next_f64() < f.loss_probability;
        if !disconnected && !silent && !lost {
            let frame = Frame { seq: (k + 1) as u32, time_us: (now_s * 1e6).round() as u64, msg: Message::Sensor(sensor) };
            let mut bytes = protocol::encode(&frame).as_slice().to_vec();
            if at(f.malformed_at_s, now_s) {
                let i = (dice.next_f64() * bytes.len() as f64) as usize % bytes.len();
                bytes[i] ^= 0x40;
            }
            let extra = f.delay_s + f.jitter_s * dice.next_f64();
            if extra > 0.0 {
                outbox.push((Instant::now() + Duration::from_secs_f64(extra), bytes));
            } else {
                link.send_raw(&bytes).map_err(|e| e.to_string())?;
            }
        }
        let host_quiet = match last_command_tick {
            Some(t) => k - t > quiet_limit,
            None => k > 2 * quiet_limit,
        };
        if stop.load(Ordering::Relaxed) || host_quiet || now_s >= config.max_episode_s {
            break;
        }
    }
    Ok(rec)
}

/// Where the assistant lets go of the pendulum, rad.
pub const ASSIST_LIFT_RAD: f64 = 0.02;

/// How long a cart stands stranded beyond a switch before the assistant
/// pushes it back, s.
pub const ASSIST_PUSH_AFTER_S: f64 = 1.0;

/// The person at the rig between runs (`FaultPlan::assist_after_s`).
#[derive(Default)]
struct Assistant {
    /// Ticks since the motor was last enabled.
    disabled_ticks: u64,
    /// Ticks the cart has stood beyond the soft limit (the switch cut the motor).
    stranded_ticks: u64,
}

impl Assistant {
    fn step(&mut self, batch: &mut Batch, model: &env_core::Model, enabled: bool, after_s: f64) -> Result<(), String> {
        let after = (after_s / model.period_s).round().max(1.0) as u64;
        let push_after = (ASSIST_PUSH_AFTER_S / model.period_s).round() as u64;
        let s = batch.state(0);
        self.disabled_ticks = if enabled { 0 } else { self.disabled_ticks + 1 };
        let stranded = !model.motor_enabled(s.x_m) && s.x_dot_m_s.abs() < 1e-3;
        self.stranded_ticks = if stranded { self.stranded_ticks + 1 } else { 0 };
        if self.stranded_ticks >= push_after {
            // Push the cart back inside the soft limit by hand: the motor
            // cannot drive it back from beyond the switch.
            let x_m = s.x_m.signum() * (model.soft_limit_m - 0.05).max(0.0);
            batch.set_state(0, env_core::State { x_m, x_dot_m_s: 0.0, ..s }).map_err(|e| e.to_string())?;
            self.stranded_ticks = 0;
        } else if self.disabled_ticks >= after && s.theta_rad.abs() > 0.05 {
            // Lift the pendulum and let go of it still, a little off upright
            // (no hand finds the unstable equilibrium exactly).
            batch.set_state(0, env_core::State { theta_rad: ASSIST_LIFT_RAD, theta_dot_rad_s: 0.0, ..s }).map_err(|e| e.to_string())?;
            self.disabled_ticks = 0;
        }
        Ok(())
    }
}

/// A virtual rig served on a fresh loopback UDP port (tests, benchmarks).
pub struct Loopback {
    /// Where it listens: connect a host's `UdpTransport` here.
    pub addr: std::net::SocketAddr,
    /// Set to end the serving thread.
    pub stop: Arc<AtomicBool>,
    pub thread: std::thread::JoinHandle<Result<Vec<EpisodeRecord>, String>>,
}

impl Loopback {
    /// The rig's address as a `--rig` URL.
    pub fn url(&self) -> String {
        format!("udp://{}", self.addr)
    }
}

/// Starts [`serve`] on a fresh loopback UDP port, on its own thread.
pub fn spawn_loopback(config: VirtualRigConfig) -> std::io::Result<Loopback> {
    let server = crate::transport::UdpTransport::bind(([127, 0, 0, 1], 0).into())?;
    let addr = server.local_addr();
    let stop = Arc::new(AtomicBool::new(false));
    let thread = spawn(config, Box::new(server), stop.clone());
    Ok(Loopback { addr, stop, thread })
}

/// Starts [`serve`] on its own thread.
pub fn spawn(
    config: VirtualRigConfig,
    transport: Box<dyn Transport>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<Result<Vec<EpisodeRecord>, String>> {
    std::thread::Builder::new()
        .name("virtual-rig".into())
        .spawn(move || serve(&config, transport, stop))
        .expect("spawn virtual-rig thread")
}
