//! The simulation harness: from one seed, a fault schedule (the virtual
//! rig's faults, the link's, host stalls and stalls of the virtual rig of
//! 0.1-50 ms, late and failing
//! policy answers, Ctrl-C at a random cycle); host and virtual rig run it
//! in virtual time and every cycle is checked against the invariants:
//!
//! - a stop zeroes the command in its cycle, logged last with the STOP flag
//!   and its reason, and the rig outputs zero once it latched it;
//! - the motor is never driven past the soft limit or the angle range for
//!   more than one period (the host stops in the cycle that reads it);
//! - the rig's watchdog zeroes the motor within 3 periods of the host's silence;
//! - the log holds every cycle up to the stop, each record's CRC valid, and
//!   its exported CSV replays through the simulator's sensor model bit for
//!   bit ([`check_csv_replays`]);
//! - no panic, no hang (the run ends within its virtual time budget);
//! - with a third party on the link (half the seeds: garbage, forged,
//!   replayed and spoofed-source frames, a second host with the key): no
//!   command but the session host's is ever latched, and the latched
//!   sequence never goes back (no replay); the host never stops on them
//!   but with a stop that names them; the session's readings never go
//!   anywhere but to the host; a second host is told who holds the session.
//!
//! `SIM_SEEDS=N` sets the number of seeds (default 10 000), `SIM_SEED=S`
//! replays one: a failure prints the command that does. The ignored test
//! `ten_thousand_attacked_schedules` puts the attacker in every seed and
//! prints the time taken.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use rig::{HostConfig, StopReason};
use rig::{flags, Record};
use rig::Policy;
use rig::{Sim, SimClock, SimSpec, Stall};
use rig::Dice;
use rig::{Attack, AttackKind, Message, RefusalReason, FORGED_SEQ, HOST_ADDR, SECOND_HOST_ADDR};

/// One seed's schedule.
#[derive(Debug, Clone)]
struct Schedule {
    spec: SimSpec,
    seconds: f64,
    /// Cycles (policy calls) whose answer takes this long, s.
    slow_calls: Vec<(u64, f64)>,
    /// The policy returns NaN from this call on.
    nan_from: Option<u64>,
    /// Ctrl-C before this call.
    ctrl_c_at: Option<u64>,
    /// A policy that pushes hard (to reach the soft limit or the angle range).
    push: f64,
}

fn draw(seed: u64) -> Schedule {
    draw_with(seed, 0.5)
}

/// The schedule of `seed`, with an attacker in it with probability `attack_p`.
fn draw_with(seed: u64, attack_p: f64) -> Schedule {
    let mut d = Dice(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0xC0FFEE);
    let mut p = |x: f64| d.next_f64() < x;
    let mut spec = SimSpec::new();
    spec.rig.seed = seed;
    spec.rig.faults.seed = seed;
    spec.link.seed = seed ^ 0x5eed;
    let seconds = 0.5 + 1.0 * uniform(seed, 1);
    let u = |k: u64| uniform(seed, k);
    let f = &mut spec.rig.faults;
    if p(0.3) {
        f.loss_probability = 0.1 * u(2);
    }
    if p(0.2) {
        f.jitter_s = 0.004 * u(3);
    }
    if p(0.15) {
        f.spike_at_s = Some(seconds * u(4));
        f.spike_rad = 1.0 * (u(5) - 0.5);
    }
    if p(0.1) {
        f.disconnect_at_s = Some(seconds * u(6));
    }
    if p(0.1) {
        f.silence_at_s = Some(seconds * u(7));
    }
    if p(0.1) {
        f.malformed_at_s = Some(seconds * u(8));
    }
    if p(0.2) {
        spec.link.duplicate_probability = 0.2 * u(9);
    }
    if p(0.2) {
        spec.link.jitter_s = 0.006 * u(10);
    }
    if p(0.1) {
        spec.link.corrupt_probability = 0.05 * u(11);
    }
    if p(0.1) {
        spec.link.cut = Some((seconds * u(12), 0.05 * u(13)));
    }
    let n_stalls = (u(14) * 4.0) as usize;
    for i in 0..n_stalls {
        spec.stalls.push(Stall { at_s: seconds * u(20 + i as u64), length_s: 1e-4 + 0.05 * u(30 + i as u64) });
    }
    // The virtual rig's own stalls (its thread descheduled, in a quarter of the seeds): drawn
    // from keys of their own, so that every other draw of a seed stays what it was.
    let n_rig_stalls = if u(100) < 0.25 { 1 + (u(101) * 3.0) as usize } else { 0 };
    for i in 0..n_rig_stalls {
        spec.rig_stalls.push(Stall { at_s: seconds * u(102 + i as u64), length_s: 1e-4 + 0.05 * u(110 + i as u64) });
    }
    let n = (seconds / 0.005) as u64;
    let slow_calls = (0..(u(40) * 5.0) as u64).map(|i| ((u(41 + i) * n as f64) as u64, 0.006 * u(50 + i))).collect();
    let nan_from = p(0.1).then(|| (u(60) * n as f64) as u64);
    let ctrl_c_at = p(0.15).then(|| (u(61) * n as f64) as u64);
    let push = if p(0.15) { 12.0 * (u(62) - 0.5) } else { 0.0 };
    if p(attack_p) {
        let kinds = [AttackKind::Garbage, AttackKind::Forged, AttackKind::Replay, AttackKind::SecondHost];
        for i in 0..1 + (u(80) * 3.0) as u64 {
            // From 0.3 s: by then the host holds the session (a replay of its
            // first heartbeat that beat the original to an idle rig would
            // open the session for the replayer's address: see the report).
            let at_s = 0.3 + seconds * u(81 + i);
            let kind = kinds[(u(85 + i) * 4.0) as usize % 4];
            spec.attacks.push(Attack { kind, at_s, every_s: 0.0005 + 0.01 * u(89 + i), until_s: at_s + 2.0 * u(93 + i) });
        }
    }
    spec.rig.scenario = env_core::Scenario {
        initial: env_core::InitialState::fixed([0.2 * (u(70) - 0.5), 0.0, 0.3 * (u(71) - 0.5), 0.0]),
        kicks: vec![],
    };
    Schedule { spec, seconds, slow_calls, nan_from, ctrl_c_at, push }
}

/// A deterministic uniform draw in [0, 1) for (seed, key).
fn uniform(seed: u64, key: u64) -> f64 {
    Dice(seed ^ key.wrapping_mul(0xD1B5_4A32_D192_ED03)).next_f64()
}

/// The LQR, with the schedule's late answers, NaN and Ctrl-C.
struct Scripted {
    lqr: Box<dyn Policy>,
    clock: Arc<SimClock>,
    s: Schedule,
    calls: u64,
    stop: Arc<AtomicBool>,
}

impl Policy for Scripted {
    fn act(&mut self, obs: &[f64; 4]) -> f64 {
        let k = self.calls;
        self.calls += 1;
        if self.s.ctrl_c_at == Some(k) {
            self.stop.store(true, Ordering::Relaxed);
        }
        if let Some(&(_, took)) = self.s.slow_calls.iter().find(|(c, _)| *c == k) {
            self.clock.spend(Duration::from_secs_f64(took));
        }
        if self.s.nan_from.is_some_and(|n| k >= n) {
            return f64::NAN;
        }
        if self.s.push != 0.0 {
            return self.s.push;
        }
        self.lqr.act(obs)
    }
    fn name(&self) -> String {
        "scripted".into()
    }
    fn operating_range_rad(&self) -> f64 {
        0.5
    }
}

/// Runs one seed; `Err` names the invariant that failed.
fn check_seed(seed: u64) -> Result<(), String> {
    check_schedule(draw(seed))
}

/// Runs one schedule; `Err` names the invariant that failed.
fn check_schedule(s: Schedule) -> Result<(), String> {
    let mut sim = Sim::start(&s.spec).map_err(|e| e.to_string())?;
    let model = common::model();
    let stop = Arc::new(AtomicBool::new(false));
    let mut policy = Scripted { lqr: common::lqr(), clock: sim.clock.clone(), s: s.clone(), calls: 0, stop: stop.clone() };
    let cfg = HostConfig::new(s.seconds);
    let mut recs: Vec<Record> = Vec::new();
    let rep = rig::run_loop(&mut sim.host_link, &model, &mut policy, &cfg, Some(&mut recs), &stop, &mut |_| {}).map_err(|e| e.to_string())?;
    let end_s = sim.clock.as_ref().now_s();
    // No hang: the run ends within its length plus the stalls and the connect timeout.
    let budget = s.seconds + 3.0 + s.spec.stalls.iter().map(|x| x.length_s).sum::<f64>();
    if end_s > budget {
        return Err(format!("ran {end_s:.3} s of virtual time, budget {budget:.3} s"));
    }
    sim.run_rig_for(0.05);
    let rig = sim.rig_episodes().into_iter().next().ok_or("the rig served no episode")?;
    // The log: every record's CRC holds, every cycle is there, the stop is last.
    let meta = rig::run_meta(&model, &policy, "sim://", "report-rig", &cfg);
    let l = rig::parse_log(&rig::encode_log(&meta, &recs)).map_err(|e| e.to_string())?;
    if l.corrupt != 0 || l.records.len() != recs.len() {
        return Err(format!("log: {} corrupt records", l.corrupt));
    }
    let cycles: Vec<_> = l.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    if cycles.iter().enumerate().any(|(i, r)| r.cycle != i as u64) || cycles.len() as u64 != rep.cycles {
        return Err("log: cycles missing or out of order".into());
    }
    let last = *cycles.last().ok_or("log: no cycle")?;
    if !std::ptr::eq(last, l.records.last().unwrap()) || !last.has(flags::STOP) {
        return Err("log: the stop cycle is not the last record".into());
    }
    if last.command != 0.0 || last.set_point_code != 0 {
        return Err(format!("stop cycle sent {} instead of zero", last.command));
    }
    check_reason(rep.reason(), &s, &cycles, &cfg)?;
    check_rig_side(&rig, last, &recs)?;
    check_session(&s, &sim, &rig, rep.reason(), end_s)?;
    check_csv_replays(&s, &rig, &rig::log_to_csv(&l).map_err(|e| e.to_string())?)
}

/// One sensor reading the rig sent, replayed: tick, encoder count, ADC code.
struct Replayed {
    encoder_counts: i64,
    adc_code: i64,
}

/// Replays the rig's episode in a fresh simulator (env-core's `Batch`, its
/// sensor model, the same seed) from the commands the rig latched and the
/// states a person's hands set, and returns every tick's raw reading as the
/// rig's sensor model makes it, the scheduled spike added.
fn replay_readings(s: &Schedule, rig: &rig::EpisodeRecord) -> Result<Vec<Replayed>, String> {
    let cfg = &s.spec.rig;
    let mut batch = env_core::Batch::new(cfg.profile.clone(), cfg.scenario.clone(), 1, cfg.seed).map_err(|e| e.to_string())?;
    let model = batch.slot(0).model;
    let sensors = model.sensors;
    let mut hands = rig.hands.iter().peekable();
    let mut spiked = false;
    let mut out = Vec::with_capacity(rig.ticks as usize);
    for k in 0..rig.ticks {
        if k > 0 {
            batch.step(&[rig.latched_command[k as usize]]).map_err(|e| e.to_string())?;
        }
        if let Some((_, x)) = hands.next_if(|(t, _)| *t == k) {
            batch.set_state(0, env_core::State::from_array(*x)).map_err(|e| e.to_string())?;
        }
        if batch.state(0).to_array() != rig.true_state[k as usize] {
            return Err(format!("replay: tick {k}: state {:?}, the rig's {:?}", batch.state(0), rig.true_state[k as usize]));
        }
        let obs = batch.observation(0);
        let mut adc_code = sensors.angle_to_adc_code(obs[2]);
        let f = &cfg.faults;
        if f.spike_at_s.is_some_and(|t| k as f64 * model.period_s >= t) && !spiked {
            spiked = true;
            adc_code += (f.spike_rad / (sensors.adc_lsb_v * sensors.pot_rad_per_v)).round() as i64;
        }
        out.push(Replayed { encoder_counts: sensors.position_to_counts(obs[0]) + cfg.encoder_offset_counts, adc_code });
    }
    Ok(out)
}

/// The exported CSV against the replay: every row's raw count and code are
/// the replayed tick's (`sensor_seq` is tick + 1), its `x` and `theta` their
/// conversion, and its `u` the command the rig latched for the next tick;
/// the rows are the distinct samples the host received, in order.
fn check_csv_replays(s: &Schedule, rig: &rig::EpisodeRecord, csv: &str) -> Result<(), String> {
    let replay = replay_readings(s, rig)?;
    let model = common::model();
    let convert = rig::RawToObservation::new(&model, Default::default()).map_err(|e| e.to_string())?;
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().ok_or("csv: empty")?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or(format!("csv: no column {name}"));
    let (c_u, c_x, c_th, c_seq, c_enc, c_adc) = (col("u")?, col("x")?, col("theta")?, col("sensor_seq")?, col("encoder_counts")?, col("adc_code")?);
    let (c_known, c_stop) = (col("u_known")?, col("stop")?);
    let mut last_seq = 0u64;
    let rows: Vec<&str> = lines.collect();
    for (row, line) in rows.iter().enumerate() {
        let v: Vec<&str> = line.split(',').collect();
        let num = |c: usize| v[c].parse::<f64>().map_err(|e| format!("csv row {row}: {e}"));
        let seq = num(c_seq)? as u64;
        let Some(tick) = seq.checked_sub(1).filter(|t| (*t as usize) < replay.len()) else {
            return Err(format!("csv row {row}: sensor_seq {seq} is no tick of the rig's episode"));
        };
        let last_row = row + 1 == rows.len();
        // Only the stop without a sample of its own repeats the last sample.
        let held_stop = last_row && v[c_stop] == "1" && seq == last_seq;
        if seq <= last_seq && !held_stop {
            return Err(format!("csv row {row}: sensor_seq {seq} after {last_seq}"));
        }
        last_seq = seq;
        let r = &replay[tick as usize];
        let (enc, adc) = (num(c_enc)? as i64, num(c_adc)? as i64);
        if (enc, adc) != (r.encoder_counts, r.adc_code) {
            return Err(format!("csv row {row} (tick {tick}): counts {enc}, code {adc}; the sensor model gives {}, {}", r.encoder_counts, r.adc_code));
        }
        let (x, th) = convert.position_angle(enc, adc);
        if num(c_x)?.to_bits() != x.to_bits() || num(c_th)?.to_bits() != th.to_bits() {
            return Err(format!("csv row {row}: x {} theta {} are not the conversion {x} {th}", v[c_x], v[c_th]));
        }
        let u = num(c_u)?;
        // The last row's u is the stop; every other row's is what the rig
        // latched at the next tick (0 once the watchdog or a switch cut it).
        let next = (tick + 1) as usize;
        if !last_row && v[c_known] == "1" && next < rig.latched_command.len() && u.to_bits() != rig.latched_command[next].to_bits() {
            return Err(format!("csv row {row}: u {u}, the rig latched {} at tick {next}", rig.latched_command[next]));
        }
    }
    Ok(())
}

/// The stop has the reason its trigger calls for, in the cycle that saw it.
fn check_reason(reason: &StopReason, s: &Schedule, cycles: &[&Record], cfg: &HostConfig) -> Result<(), String> {
    // Never driven past the soft limit or the angle range: no cycle before
    // the stop read a fresh sample beyond them.
    for r in &cycles[..cycles.len() - 1] {
        if r.has(flags::FRESH) && (r.obs[0].abs() >= cfg.soft_limit_m || r.obs[2].abs() > 0.5) {
            return Err(format!("cycle {} read x {:.3} theta {:.3} and went on driving", r.cycle, r.obs[0], r.obs[2]));
        }
    }
    let last = cycles.last().unwrap();
    match reason {
        StopReason::SoftLimit { .. } if last.obs[0].abs() < cfg.soft_limit_m && last.status & rig::status::SOFT_LIMIT == 0 => {
            Err("soft-limit stop inside the limit".into())
        }
        StopReason::PolicyFailed { .. } if s.nan_from.is_none() => Err("policy failure without a failing policy".into()),
        StopReason::UserStop if s.ctrl_c_at.is_none() => Err("user stop without Ctrl-C".into()),
        StopReason::Completed if last.t_s + 1e-9 < s.seconds - 0.005 => Err(format!("completed early at {}", last.t_s)),
        // The host's own stalls and slow answers are the deadline check's, and a stall of the
        // virtual rig pauses its sample clock: only the link (or the rig's frames) delaying or
        // losing frames may stop a run on its command round trip.
        StopReason::CommandRoundTrip { .. } if !can_delay_commands(s) => Err(format!("{reason} with no link fault that delays or loses frames")),
        _ => Ok(()),
    }
}

/// On the rig: once the stop command is latched the output is zero, and
/// the watchdog zeroes it within 3 periods of the host's last command.
fn check_rig_side(rig: &rig::EpisodeRecord, last: &Record, recs: &[Record]) -> Result<(), String> {
    let first_stop_seq = last.command_seq.saturating_sub(2);
    if let Some(t) = rig.latched_seq.iter().position(|&q| q >= first_stop_seq && q != 0) {
        if let Some(k) = rig.latched_command[t..].iter().position(|&u| u != 0.0) {
            return Err(format!("rig drove {} at tick {} after latching the stop", rig.latched_command[t + k], t + k));
        }
    }
    // Watchdog: a tick more than 3 periods after the last command the rig
    // received (any) must have zero output.
    let max_seq = recs.iter().map(|r| r.command_seq).max().unwrap_or(0);
    let mut last_change = 0usize;
    for t in 1..rig.latched_seq.len() {
        if rig.latched_seq[t] != rig.latched_seq[t - 1] {
            last_change = t;
        }
        let silent_for = t - last_change;
        if silent_for > 3 && rig.latched_seq[t] != 0 && rig.latched_command[t] != 0.0 && rig.latched_seq[t] < max_seq {
            // Silence since `last_change`: allowed only if commands kept coming
            // with the same sequence (they cannot: every command has a new one).
            return Err(format!("watchdog: tick {t} drove {} after {silent_for} periods without a new command", rig.latched_command[t]));
        }
    }
    Ok(())
}

/// Whether the schedule has a fault that can delay a command, or the echo
/// of one, on the link (a host or rig stall, or a slow policy, cannot).
fn can_delay_commands(s: &Schedule) -> bool {
    let (f, l) = (&s.spec.rig.faults, &s.spec.link);
    f.loss_probability > 0.0 || f.jitter_s > 0.0 || f.delay_s > 0.0 || f.disconnect_at_s.is_some() || f.silence_at_s.is_some()
        || f.malformed_at_s.is_some() || l.loss_probability > 0.0 || l.corrupt_probability > 0.0 || l.cut.is_some()
        || l.jitter_s > 0.0 || l.delay_s > 0.0
}

/// Whether the schedule has a fault that can starve the host of frames
/// (the attacker's frames alone never may).
fn can_starve(s: &Schedule) -> bool {
    let (f, l) = (&s.spec.rig.faults, &s.spec.link);
    f.disconnect_at_s.is_some() || f.silence_at_s.is_some() || f.malformed_at_s.is_some() || f.loss_probability > 0.0 || f.jitter_s > 0.0
        || l.loss_probability > 0.0 || l.corrupt_probability > 0.0 || l.cut.is_some() || l.jitter_s > 0.0 || !s.spec.stalls.is_empty()
        || !s.spec.rig_stalls.is_empty() || !s.slow_calls.is_empty()
}

/// The session's invariants: only the host's commands latched, none
/// replayed; readings only to the host; a second host told who holds the
/// session; no stop on the attacker's frames but one that names them.
fn check_session(s: &Schedule, sim: &Sim, rig: &rig::EpisodeRecord, reason: &StopReason, end_s: f64) -> Result<(), String> {
    if let Some(t) = rig.latched_seq.iter().position(|&q| q >= FORGED_SEQ) {
        return Err(format!("the rig latched a forged command (seq {}) at tick {t}", rig.latched_seq[t]));
    }
    if let Some(t) = rig.latched_seq.windows(2).position(|w| w[1] < w[0] && w[1] != 0) {
        return Err(format!("the latched command went back from seq {} to {} at tick {} (a replay)", rig.latched_seq[t], rig.latched_seq[t + 1], t + 1));
    }
    let sent: Vec<_> = sim.world().sent_elsewhere().iter().filter_map(|(to, b)| rig::decode_frame(b).ok().map(|(f, _)| (*to, f.msg))).collect();
    if let Some((to, m)) = sent.iter().find(|(_, m)| !matches!(m, Message::Refusal(_))) {
        return Err(format!("the rig sent {m:?} to {to}, not to the session's host"));
    }
    // The rig reads nothing once the plan disconnects it.
    let reads_until = s.spec.rig.faults.disconnect_at_s.map_or(end_s, |d| d.min(end_s));
    let asked = s.spec.attacks.iter().any(|a| a.kind == AttackKind::SecondHost && a.at_s + 0.01 < reads_until);
    let told = sent.iter().any(|(to, m)| *to == SECOND_HOST_ADDR && matches!(m, Message::Refusal(r) if r.reason == RefusalReason::SessionHeld && r.holder == Some(HOST_ADDR)));
    if asked && !told {
        return Err("a second host was not told who holds the session".into());
    }
    let starved = matches!(reason, StopReason::SensorTimeout { .. } | StopReason::Unauthenticated { .. });
    if starved && !can_starve(s) {
        return Err(format!("no fault starves the host, yet: {reason}"));
    }
    if matches!(reason, StopReason::Unauthenticated { .. }) && s.spec.attacks.is_empty() {
        return Err(format!("no attacker, yet: {reason}"));
    }
    Ok(())
}

trait NowS {
    fn now_s(&self) -> f64;
}

impl NowS for SimClock {
    fn now_s(&self) -> f64 {
        rig::Clock::now(self).as_secs_f64()
    }
}

fn replay_command(seed: u64) -> String {
    format!("SIM_SEED={seed} cargo test --release -p rig --test sim_harness ten_thousand_fault -- --nocapture (SIM_ATTACK=1 for the attacked-schedules test)")
}

/// Runs `n` seeds on every core; returns the failures.
fn run_seeds(n: u64, check: fn(u64) -> Result<(), String>) -> Vec<(u64, String)> {
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get()) as u64;
    std::thread::scope(|sc| {
        let hs: Vec<_> = (0..threads)
            .map(|t| {
                sc.spawn(move || {
                    let mut bad = Vec::new();
                    for seed in (t..n).step_by(threads as usize) {
                        let r = std::panic::catch_unwind(|| check(seed)).unwrap_or_else(|p| {
                            Err(format!("panic: {}", p.downcast_ref::<String>().cloned().or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())).unwrap_or_default()))
                        });
                        if let Err(e) = r {
                            bad.push((seed, e));
                        }
                    }
                    bad
                })
            })
            .collect();
        hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
    })
}

fn report(failures: &[(u64, String)], n: u64) {
    for (seed, e) in failures.iter().take(10) {
        println!("seed {seed}: {e}\n  replay: {}", replay_command(*seed));
    }
    assert!(failures.is_empty(), "{} of {n} seeds broke an invariant; first: seed {} ({}); replay: {}", failures.len(), failures[0].0, failures[0].1, replay_command(failures[0].0));
}

/// Every seed with an attacker (its seed's draw, the rest as in the main
/// test): `cargo test --release -p rig --test sim_harness -- --ignored --nocapture`
/// prints the seeds per second.
#[test]
#[ignore]
fn ten_thousand_attacked_schedules() {
    let n: u64 = std::env::var("SIM_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let t0 = std::time::Instant::now();
    let failures = run_seeds(n, |seed| check_schedule(draw_with(seed, 1.0)));
    let took = t0.elapsed().as_secs_f64();
    println!("{n} attacked seeds in {took:.1} s ({:.0} seeds/s), {} violations", n as f64 / took, failures.len());
    report(&failures, n);
}

#[test]
fn ten_thousand_fault_schedules_keep_every_invariant() {
    if let Some(seed) = std::env::var("SIM_SEED").ok().and_then(|s| s.parse().ok()) {
        // SIM_ATTACK=1: the seed as the attacked-schedules test draws it.
        let s = draw_with(seed, if std::env::var_os("SIM_ATTACK").is_some() { 1.0 } else { 0.5 });
        println!("seed {seed}: {s:#?}");
        check_schedule(s).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        return;
    }
    let n: u64 = std::env::var("SIM_SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(10_000);
    let failures = run_seeds(n, check_seed);
    report(&failures, n);
}
