//! Measured-like data from the simulator: the nominal profile plus hidden
//! effects, with sensor noise and quantization on.
//!
//! Open-loop runs use the excitations of the report's cart experiments
//! (steps and pulses, ramps) plus a chirp and a pseudo-random binary
//! sequence, with the pendulum hanging. Closed-loop runs balance the
//! pendulum with the report's best controller and tap it now and then.

use baselines::controllers::{Controller, ReportCase};
use env_core::{Actuation, Batch, EffectId, InitialState, Kick, Profile, Scenario};

use crate::data::Log;
use crate::error::{Error, Result};

/// One hidden effect: its name and the parameters it is given.
#[derive(Debug, Clone, PartialEq)]
pub struct Hidden {
    pub id: EffectId,
    pub params: Vec<(String, f64)>,
}

impl Hidden {
    /// Parses `EFFECT` or `EFFECT=key=value,key=value`.
    pub fn parse(s: &str) -> Result<Hidden> {
        let (name, rest) = s.split_once('=').unwrap_or((s, ""));
        let id = EffectId::from_name(name).ok_or_else(|| {
            Error::option(s, format!("unknown effect {name:?}; allowed: {}", env_core::effect_names().join(", ")))
        })?;
        let mut params = Vec::new();
        for kv in rest.split(',').filter(|s| !s.is_empty()) {
            let (k, v) = kv.split_once('=').ok_or_else(|| Error::option(s, format!("expected key=value, got {kv:?}")))?;
            let v: f64 = v.parse().map_err(|_| Error::option(s, format!("{k}: not a number: {v:?}")))?;
            params.push((k.to_string(), v));
        }
        Ok(Hidden { id, params })
    }

    /// Puts the effect on in `profile` with its parameters.
    pub fn apply(&self, profile: &mut Profile) -> Result<()> {
        profile.set_on(self.id, true);
        for (k, v) in &self.params {
            profile.set(&format!("effects.{}.{k}", self.id.name()), *v)?;
        }
        Ok(profile.validate()?)
    }
}

/// The open-loop command patterns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Excitation {
    /// Pulses of rising size, both signs (report's pulse experiments).
    Steps,
    /// Triangular ramps, both signs (report's ramp experiments).
    Ramps,
    /// A sine sweep from 1 to 4 Hz.
    Chirp,
    /// A pseudo-random binary sequence, 50 ms bits.
    Prbs,
    /// All of the above in turn, plus small commands near the dead zone.
    Mix,
    /// Closed loop: the report's LQR balancing the pendulum, with taps.
    Balance,
}

/// Pulses of 0.5, 0.75, 1, 1.25 x amplitude, 0.3 s each, both signs.
fn steps(a: f64, ts: f64) -> Vec<f64> {
    let mut u = Vec::new();
    let hold = |u: &mut Vec<f64>, v: f64, s: f64| u.extend(std::iter::repeat_n(v, (s / ts).round() as usize));
    for level in [0.5, 0.75, 1.0, 1.25] {
        hold(&mut u, level * a, 0.3);
        hold(&mut u, 0.0, 0.6);
        hold(&mut u, -level * a, 0.3);
        hold(&mut u, 0.0, 0.6);
    }
    u
}

/// Triangles up to 1.25 x amplitude over 1 s, then the same negative.
fn ramps(a: f64, ts: f64) -> Vec<f64> {
    let n = (1.0 / ts).round() as usize;
    let mut u = Vec::new();
    for sign in [1.0, -1.0] {
        u.extend((0..n).map(|k| sign * 1.25 * a * k as f64 / n as f64));
        u.extend((0..n).map(|k| sign * 1.25 * a * (n - k) as f64 / n as f64));
        u.extend(std::iter::repeat_n(0.0, n / 2));
    }
    u
}

/// 0.8 x amplitude, 1 Hz to 4 Hz over 8 s.
fn chirp(a: f64, ts: f64) -> Vec<f64> {
    let (f0, f1, dur) = (1.0, 4.0, 8.0);
    let n = (dur / ts).round() as usize;
    (0..n)
        .map(|k| {
            let t = k as f64 * ts;
            0.8 * a * (2.0 * std::f64::consts::PI * (f0 * t + (f1 - f0) * t * t / (2.0 * dur))).sin()
        })
        .collect()
}

/// +-0.9 x amplitude from a 7-bit maximal-length LFSR, 50 ms bits, 5 s.
fn prbs(a: f64, ts: f64) -> Vec<f64> {
    let bit = (0.05 / ts).round().max(1.0) as usize;
    let mut reg: u8 = 0x5b;
    let mut u = Vec::new();
    for _ in 0..100 {
        let b = ((reg >> 6) ^ (reg >> 5)) & 1;
        reg = ((reg << 1) | b) & 0x7f;
        u.extend(std::iter::repeat_n(if b == 1 { 0.9 * a } else { -0.9 * a }, bit));
    }
    u
}

/// Commands of 0.3 x amplitude: inside a typical dead zone or breakaway.
fn small(a: f64, ts: f64) -> Vec<f64> {
    let n = (0.5 / ts).round() as usize;
    let mut u = Vec::new();
    for v in [0.3 * a, 0.0, -0.3 * a, 0.0] {
        u.extend(std::iter::repeat_n(v, n));
    }
    u
}

/// The command sequence of an open-loop excitation, `seconds` long
/// (the pattern repeats), starting and ending with rest.
pub fn excitation(kind: Excitation, amplitude: f64, seconds: f64, ts: f64) -> Vec<f64> {
    let rest = vec![0.0; (0.5 / ts).round() as usize];
    let pattern: Vec<f64> = match kind {
        Excitation::Steps => steps(amplitude, ts),
        Excitation::Ramps => ramps(amplitude, ts),
        Excitation::Chirp => chirp(amplitude, ts),
        Excitation::Prbs => prbs(amplitude, ts),
        Excitation::Mix | Excitation::Balance => {
            [steps(amplitude, ts), ramps(amplitude, ts), chirp(amplitude, ts), prbs(amplitude, ts), small(amplitude, ts)].concat()
        }
    };
    let n = (seconds / ts).round() as usize;
    rest.iter().chain(pattern.iter().cycle()).take(n).copied().collect()
}

/// A default open-loop amplitude for the actuation: enough to break the
/// report rig's friction, small enough to stay inside the soft limits.
pub fn default_amplitude(actuation: Actuation) -> f64 {
    match actuation {
        Actuation::Current => 4.0,
        Actuation::Voltage => 6.0,
        Actuation::Force => 9.0,
    }
}

/// Open-loop runs add a weak centering term, `-gain * x`, to the pattern so
/// a long log does not drift into the soft limit (where the switch cuts the
/// motor and the rest of the log shows nothing). The log records the total
/// command, and the replay feeds the recorded commands, so it stays an
/// open-loop replay. 2 A/m: at 0.25 m, a fifth of the report rig's breakaway.
pub fn centering_gain_per_m(actuation: Actuation) -> f64 {
    match actuation {
        Actuation::Current => 2.0,
        Actuation::Voltage => 4.0,
        Actuation::Force => 4.5,
    }
}

/// What to synthesize.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthSpec {
    pub excitation: Excitation,
    pub seconds: f64,
    pub amplitude: f64,
    /// Initial pendulum angle, rad (pi: hanging, for open-loop runs).
    pub theta0_rad: f64,
    pub seed: u64,
    /// Balancing only: the controller balances about this cart sine,
    /// ramped in over its first period ([`env_core::Reference::ramped_in`]),
    /// as `cartpend deploy --track-sine` does on a rig. Why: the pendulum
    /// then swings fast enough for pivot damping to show.
    pub track_sine: Option<env_core::Reference>,
}

impl SynthSpec {
    pub fn open_loop(excitation: Excitation, seconds: f64, actuation: Actuation) -> SynthSpec {
        SynthSpec { excitation, seconds, amplitude: default_amplitude(actuation), theta0_rad: std::f64::consts::PI, seed: 1, track_sine: None }
    }

    pub fn balance(seconds: f64) -> SynthSpec {
        SynthSpec { excitation: Excitation::Balance, seconds, amplitude: 0.0, theta0_rad: 0.05, seed: 1, track_sine: None }
    }
}

/// The truth profile: `nominal` with the hidden effects, sensor noise and
/// quantization on (noise at the profile's values, or the catalog's).
pub fn truth_profile(nominal: &Profile, hidden: &[Hidden]) -> Result<Profile> {
    let mut p = nominal.clone();
    p.name = format!("{}+hidden", nominal.name);
    for h in hidden {
        h.apply(&mut p)?;
    }
    for id in [EffectId::SensorNoise, EffectId::EncoderQuantization, EffectId::AdcQuantization] {
        p.set_on(id, true);
    }
    Ok(p)
}

/// Simulates the truth profile and records it as a measured log.
pub fn synthesize(truth: &Profile, spec: &SynthSpec) -> Result<Log> {
    let ts = truth.rig_constants().control_period_s;
    let n = (spec.seconds / ts).round() as usize;
    let balance = spec.excitation == Excitation::Balance;
    let kicks = if balance {
        // Taps every 3 s, alternating, to excite the balancing loop.
        (1..).map(|k| k as f64 * 3.0).take_while(|t| *t < spec.seconds).enumerate()
            .map(|(k, t)| Kick { time_s: t, delta_theta_dot_rad_s: if k % 2 == 0 { 0.25 } else { -0.25 } })
            .collect()
    } else {
        vec![]
    };
    let scenario = Scenario { initial: InitialState::fixed([0.0, 0.0, spec.theta0_rad, 0.0]), kicks };
    if balance {
        let case = if truth.actuation == Actuation::Voltage { ReportCase::VoltageFiltered } else { ReportCase::CurrentDeadZone };
        let mut c = case.controller();
        return record(truth, scenario, spec.seed, n, |k, obs| c.command(&set_point_error(obs, spec.track_sine, k as f64 * ts)));
    }
    let commands = excitation(spec.excitation, spec.amplitude, spec.seconds, ts);
    let centering = centering_gain_per_m(truth.actuation);
    record(truth, scenario, spec.seed, n, |k, obs| commands[k] - centering * obs[0])
}

/// Simulates `truth` under a fixed command sequence, one value a period,
/// with nothing fed back (a designed experiment), from rest with the
/// pendulum at `theta0_rad`, as a measured log.
pub fn synthesize_feedforward(truth: &Profile, commands: &[f64], theta0_rad: f64, seed: u64) -> Result<Log> {
    let scenario = Scenario { initial: InitialState::fixed([0.0, 0.0, theta0_rad, 0.0]), kicks: vec![] };
    record(truth, scenario, seed, commands.len(), |k, _| commands[k])
}

/// `n` periods of `truth` from `scenario`, each command from `command(k,
/// observation)`, recorded as a measured log.
fn record(truth: &Profile, scenario: Scenario, seed: u64, n: usize, mut command: impl FnMut(usize, [f64; 4]) -> f64) -> Result<Log> {
    let ts = truth.rig_constants().control_period_s;
    let mut batch = Batch::new(truth.clone(), scenario, 1, seed)?;
    let mut log = Log { x_dot_m_s: Some(vec![]), theta_dot_rad_s: Some(vec![]), ..Log::default() };
    for k in 0..n {
        let obs = batch.observation(0);
        let u = command(k, obs);
        log.t_s.push(k as f64 * ts);
        log.u.push(u);
        log.x_m.push(obs[0]);
        log.theta_rad.push(obs[2]);
        log.x_dot_m_s.as_mut().unwrap().push(obs[1]);
        log.theta_dot_rad_s.as_mut().unwrap().push(obs[3]);
        batch.step(&[u])?;
    }
    Ok(log)
}

/// The observation a balancing controller sees: the cart's position and
/// velocity against the set-point of `track` at `t_s` (none: the centre).
fn set_point_error(obs: [f64; 4], track: Option<env_core::Reference>, t_s: f64) -> [f64; 4] {
    let (x_ref, v_ref) = track.map_or((0.0, 0.0), |r| r.ramped_in(t_s));
    [obs[0] - x_ref, obs[1] - v_ref, obs[2], obs[3]]
}
