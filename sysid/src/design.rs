//! Experiments to run on the rig: the ones that separate a look-alike pair
//! ([`crate::lookalike::LOOK_ALIKES`]) or identify one effect
//! ([`crate::sensitivity::identifying_experiment`]), as text and, where one
//! open-loop command sequence does it, as a checked *schedule*: the
//! commands to send, pure feedforward, with the envelope the cart stays in
//! (`cartpend sysid design --for coulomb,dead_zone --out DIR`).
//!
//! Why a design step and not a longer log: a balancing log or a mixed
//! excitation may leave a pair unseparated (Coulomb friction absorbs a dead
//! zone). The step names the experiment whose log tells them apart, so the
//! next diagnosis can.
//!
//! How a schedule is made, so that it works on the rig and not only on the
//! model it was designed on:
//! - **pure feedforward**: the commands are fixed in advance (pulse pairs,
//!   ramps and PRBS bits that come in opposite pairs, so the cart returns);
//!   a feedback term (the simulated cart's centering) would write the
//!   model's own trajectory into the command column, and the command then
//!   was exactly zero in only 2.5 % of a coast-down's samples;
//! - **sized from the breakaway**: pulses are [`BREAKAWAY_MARGIN`] times the
//!   command that breaks the largest plausible rig free (the nominal's
//!   breakaway with each member of the pair at its plausible size), so the
//!   cart slides on every rig of the pair (2 A and 3 A pulses did not move a
//!   cart that needed 2.5 A plus a dead zone);
//! - **a stated envelope**: the pulse lengths are cut until the cart,
//!   simulated on every drawn rig, stays within [`ENVELOPE_M`]; the human at
//!   the rig stops it past [`STOP_X_M`] (inside the soft limit);
//! - **checked before it is written**: the schedule is simulated on rigs
//!   drawn from each member of the pair (the nominal plus that member at its
//!   plausible size, noise on), and each log is diagnosed against the
//!   nominal; the schedule passes only if each names its own member and no
//!   ambiguity. Otherwise the pulses are enlarged and the check repeated; a
//!   schedule that never passes is not written.

use std::f64::consts::PI;

use env_core::effects::kinds;
use env_core::{Actuation, EffectId, Model, Profile};

use crate::candidates::{candidate, main_key, refit_candidate};
use crate::data::Log;
use crate::lookalike::LOOK_ALIKES;
use crate::options::Options;
use crate::sensitivity::identifying_experiment;
use crate::synth::{excitation, feedforward, truth_profile, Excitation};
use crate::workflow::diagnose;

/// The starting angle of a free swing: 0.3 rad from hanging (the swing's
/// decay is then the pivot's friction alone).
pub const FREE_SWING_FROM_HANGING_RAD: f64 = 0.3;
/// Pulses are this many times the command that breaks the stiffest drawn
/// rig free.
pub const BREAKAWAY_MARGIN: f64 = 1.5;
/// The cart must stay within this of its start on every drawn rig, m.
pub const ENVELOPE_M: f64 = 0.3;
/// Stop the run by hand (amplifier off) once the cart passes this, m: a
/// rig unlike every drawn one; inside the report rig's 0.5 m soft limit.
pub const STOP_X_M: f64 = 0.4;
/// Enlargements of the pulses tried when the check fails.
pub const CHECK_ATTEMPTS: usize = 3;

/// One experiment of a design.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignStep {
    /// The effects it identifies or separates (catalog names).
    pub effects: Vec<&'static str>,
    /// What to run and why it tells them apart.
    pub experiment: &'static str,
    /// The open-loop schedule that does it, if one command sequence can
    /// (else the text says what to run, e.g. two drives).
    pub plan: Option<Plan>,
}

/// An open-loop run before it is checked: the shape of its commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan {
    pub shape: Shape,
    /// Initial pendulum angle, rad (pi: hanging; pi - 0.3 for a free swing).
    pub theta0_rad: f64,
    pub seconds: f64,
}

/// The command patterns of a schedule. Each is made of parts that cancel
/// (a pulse and its negative, a ramp up and its mirror), so a feedforward
/// run returns the cart near its start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Pulse pairs, each followed by zero command while the cart slides.
    CoastDowns,
    /// Triangular ramps from rest, both signs, slow and fast.
    Ramps,
    /// PRBS bits each followed by its negative (Manchester coded): up to
    /// 10 Hz, no drift.
    PairedPrbs,
    /// No command (a free swing, or the pendulum hanging at rest).
    Rest,
    /// One of the simulator's open-loop excitations, both signs alike.
    Excitation(Excitation),
}

/// A schedule that passed its check: what to send the rig and what to expect.
#[derive(Debug, Clone, PartialEq)]
pub struct Schedule {
    /// Commands, one per period (A or V), fixed in advance.
    pub u: Vec<f64>,
    pub period_s: f64,
    pub theta0_rad: f64,
    /// The pulse size and hold it was made with (command units, s).
    pub amplitude: f64,
    pub hold_s: f64,
    /// The largest |x - x0| over the drawn rigs, m (within [`ENVELOPE_M`]).
    pub predicted_travel_m: f64,
    /// Per drawn rig: what it was, and what its diagnosis named.
    pub checks: Vec<Check>,
}

/// One drawn rig of a schedule's check and what its log's diagnosis named.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub drawn: String,
    pub expected: &'static str,
    pub named: Vec<String>,
    pub ambiguous: bool,
    pub travel_m: f64,
    pub passed: bool,
}

/// The open-loop pattern of a pair's separating experiment.
fn pair_shape(a: EffectId, b: EffectId) -> Option<Shape> {
    use EffectId::*;
    match (a, b) {
        // pulses followed by zero command while the cart slides: coast-downs
        (Coulomb, DeadZone) => Some(Shape::CoastDowns),
        (Stiction, DeadZone) => Some(Shape::Ramps),
        // 50 ms bits reach 10 Hz, where a lag attenuates and a delay only shifts
        (Delay, AmpLag) => Some(Shape::PairedPrbs),
        // the pivot pair: a free swing (no command)
        (PivotDamping, PivotCoulomb) => Some(Shape::Rest),
        // needs two drives or two supply levels: not one command sequence
        _ => None,
    }
}

/// The open-loop pattern of one effect's identifying experiment.
fn single_shape(id: EffectId) -> Option<Shape> {
    use EffectId::*;
    match id {
        PivotDamping | PivotCoulomb | AngleOffset => Some(Shape::Rest),
        Delay | AmpLag => Some(Shape::PairedPrbs),
        MotorInertia | Coulomb => Some(Shape::CoastDowns),
        BackEmf | Stiction | DeadZone => Some(Shape::Ramps),
        // beyond the amplifier's limit: the amplitude is the user's to choose
        Saturation => None,
        _ => Some(Shape::Excitation(Excitation::Mix)),
    }
}

/// The plan of a step: the pivot experiments swing freely from 0.3 rad.
fn plan(shape: Shape, effects: &[EffectId], seconds: f64) -> Plan {
    let swing = effects.iter().all(|e| matches!(e, EffectId::PivotDamping | EffectId::PivotCoulomb));
    Plan { shape, theta0_rad: if swing { PI - FREE_SWING_FROM_HANGING_RAD } else { PI }, seconds }
}

/// The experiments for `effects`: one per look-alike pair among them (the
/// separating experiment), then one per effect not in such a pair (its
/// identifying experiment). Each open-loop run lasts `seconds`; its
/// schedule is made and checked by [`schedule`].
pub fn design(effects: &[EffectId], seconds: f64) -> Vec<DesignStep> {
    let mut steps = Vec::new();
    let mut covered: Vec<EffectId> = Vec::new();
    for &(a, b, text) in LOOK_ALIKES {
        if effects.contains(&a) && effects.contains(&b) {
            let plan = pair_shape(a, b).map(|s| plan(s, &[a, b], seconds));
            steps.push(DesignStep { effects: vec![a.name(), b.name()], experiment: text, plan });
            covered.extend([a, b]);
        }
    }
    for &id in effects {
        if !covered.contains(&id) {
            let plan = single_shape(id).map(|s| plan(s, &[id], seconds));
            steps.push(DesignStep { effects: vec![id.name()], experiment: identifying_experiment(id), plan });
            covered.push(id);
        }
    }
    steps
}

/// The commands of `shape` at pulse size `a` and hold `hold_s`, `seconds`
/// long (the pattern repeats), starting and ending with 0.5 s of rest.
pub fn commands(shape: Shape, a: f64, hold_s: f64, seconds: f64, ts: f64) -> Vec<f64> {
    let n = (seconds / ts).round() as usize;
    let rest = (0.5 / ts).round() as usize;
    let steps = |s: f64| ((s / ts).round() as usize).max(1);
    let mut pattern: Vec<f64> = Vec::new();
    let mut hold = |v: f64, s: f64| pattern.extend(std::iter::repeat_n(v, steps(s)));
    match shape {
        Shape::Rest => return vec![0.0; n],
        Shape::CoastDowns => {
            for level in [1.0, 1.25, 1.5] {
                for sign in [1.0, -1.0] {
                    hold(sign * level * a, hold_s);
                    hold(0.0, 1.0);
                }
            }
        }
        Shape::Ramps => {
            for (peak, ramp_s) in [(1.25, 4.0 * hold_s), (1.25, 2.0 * hold_s)] {
                for sign in [1.0, -1.0] {
                    let k = steps(ramp_s);
                    pattern.extend((0..k).map(|j| sign * peak * a * j as f64 / k as f64));
                    pattern.extend((0..k).map(|j| sign * peak * a * (k - j) as f64 / k as f64));
                    pattern.extend(std::iter::repeat_n(0.0, steps(0.5)));
                }
            }
        }
        Shape::PairedPrbs => {
            let mut reg: u8 = 0x5b;
            for _ in 0..127 {
                let b = ((reg >> 6) ^ (reg >> 5)) & 1;
                reg = ((reg << 1) | b) & 0x7f;
                let v = if b == 1 { a } else { -a };
                hold(v, hold_s);
                hold(-v, hold_s);
            }
            hold(0.0, 0.5);
        }
        Shape::Excitation(x) => pattern = excitation(x, a, 12.0, ts)[rest..].to_vec(),
    }
    let body = n.saturating_sub(2 * rest);
    let mut u = vec![0.0; rest.min(n)];
    let cycled: Vec<f64> = pattern.iter().cycle().take(body).copied().collect();
    // An excitation (a chirp, a PRBS) is not built of cancelling parts: kept whole.
    u.extend(if matches!(shape, Shape::Excitation(_)) { cycled } else { whole_parts(cycled, a) });
    u.resize(n, 0.0);
    u
}

/// `cycled` cut after its last sample where the impulse so far is back at
/// zero (zeros after it). Why: a pattern repeated to fill the log and cut
/// mid-cycle ends on a lone pulse (a 20 s coast-down ended on +8.75 A for
/// 0.3 s, a net 2.6 A s), and the cart leaves the rail's centre for good.
fn whole_parts(mut cycled: Vec<f64>, a: f64) -> Vec<f64> {
    let tolerance = 1e-9 * (1.0 + a.abs());
    let mut sum = 0.0;
    let mut cut = 0;
    for (i, v) in cycled.iter().enumerate() {
        sum += v;
        if sum.abs() <= tolerance * (i + 1) as f64 {
            cut = i + 1;
        }
    }
    cycled[cut..].iter_mut().for_each(|v| *v = 0.0);
    cycled
}

/// The first pulse size and hold of a shape: the hold at its longest
/// (the envelope search cuts it), the size from the breakaway.
fn first_hold_s(shape: Shape) -> f64 {
    match shape {
        Shape::CoastDowns => 0.3,
        Shape::Ramps => 0.5,
        Shape::PairedPrbs => 0.05,
        Shape::Rest | Shape::Excitation(_) => 0.3,
    }
}

/// The rigs a step is checked on: the nominal with each of its effects at
/// its plausible size (a missing effect, or one on at zero, at its catalog
/// value; one already on at 1.5 times its value, a whole number one more),
/// named for the report.
pub fn drawn_rigs(nominal: &Profile, effects: &[&'static str]) -> Vec<(String, &'static str, Profile)> {
    effects
        .iter()
        .filter_map(|name| {
            let id = EffectId::from_name(name)?;
            let key = main_key(id, nominal.actuation);
            let now = nominal.value(id, key);
            // An effect on at zero (report-rig's current dead zone) is as missing.
            let (c, v) = if nominal.is_on(id) && now != 0.0 {
                let c = refit_candidate(id, nominal, f64::INFINITY)?;
                let v = if c.scale == crate::optimize::Scale::Integer { now + 1.0 } else { 1.5 * now };
                let v = v.clamp(c.low, c.high);
                (c, v)
            } else {
                let c = candidate(id, nominal, 12.0)?;
                let spec = id.spec().params.iter().find(|p| p.key == key)?;
                let v = spec.default.clamp(c.low, c.high);
                (c, v)
            };
            let rig = c.apply(nominal, v)?;
            Some((format!("{name} {key} = {v:.4}"), *name, rig))
        })
        .collect()
}

/// The command that breaks the rig of `p` free at rest, in its command
/// unit: its breakaway (or sliding) force over the drive gain, plus the
/// amplifier's dead zone.
pub fn breakaway_command(p: &Profile) -> f64 {
    let Ok(m) = Model::from_profile(p) else { return 0.0 };
    let force = p.params::<kinds::Stiction>().breakaway_n.max(p.params::<kinds::Coulomb>().coulomb_n);
    if m.drive.gain_n_per_unit > 0.0 {
        force / m.drive.gain_n_per_unit + m.amp.dead_zone
    } else {
        0.0
    }
}

/// The amplifier's limit of `p` in its command unit (infinite for force).
fn command_limit(p: &Profile) -> f64 {
    let s = p.values::<kinds::Saturation>();
    match p.actuation {
        Actuation::Current => s.max_current_a,
        Actuation::Voltage => s.max_voltage_v,
        Actuation::Force => f64::INFINITY,
    }
}

/// The checked schedule of `plan` for a step of `effects` on `nominal`, or
/// why none passed. The pulse size starts at [`BREAKAWAY_MARGIN`] times
/// the stiffest drawn rig's breakaway command; the hold is cut until every
/// drawn rig stays in [`ENVELOPE_M`]; then each drawn rig's log is
/// diagnosed. A failed check enlarges the pulses by a quarter and tries
/// again, [`CHECK_ATTEMPTS`] times.
pub fn schedule(plan: &Plan, effects: &[&'static str], nominal: &Profile, seed: u64) -> Result<Schedule, String> {
    let ts = nominal.rig_constants().control_period_s;
    let rigs = drawn_rigs(nominal, effects);
    let stiffest = rigs.iter().map(|(_, _, p)| breakaway_command(p)).fold(breakaway_command(nominal), f64::max);
    let limit = command_limit(nominal);
    let mut amplitude = if plan.shape == Shape::Rest { 0.0 } else { (BREAKAWAY_MARGIN * stiffest).max(0.5 * crate::synth::default_amplitude(nominal.actuation)) };
    let mut failures = Vec::new();
    for _ in 0..CHECK_ATTEMPTS {
        amplitude = amplitude.min(limit / 1.5);
        let (u, hold_s, travel) = within_envelope(plan, amplitude, &rigs, ts, seed)?;
        let checks: Vec<Check> = rigs.iter().map(|(drawn, expected, rig)| check_one(&u, plan.theta0_rad, drawn, *expected, rig, nominal, seed)).collect();
        if checks.iter().all(|c| c.passed) {
            return Ok(Schedule { u, period_s: ts, theta0_rad: plan.theta0_rad, amplitude, hold_s, predicted_travel_m: travel, checks });
        }
        failures.push(format!("pulses {amplitude:.2}, hold {hold_s:.3} s: {}", describe_checks(&checks)));
        if plan.shape == Shape::Rest {
            break;
        }
        amplitude *= 1.25;
    }
    Err(format!("no schedule passed its check: {}", failures.join("; ")))
}

/// What each drawn rig's diagnosis named, for a failed check's message.
fn describe_checks(checks: &[Check]) -> String {
    let each: Vec<String> = checks
        .iter()
        .map(|c| format!("{} -> {}{}", c.drawn, if c.named.is_empty() { "nothing".into() } else { c.named.join(", ") }, if c.ambiguous { " (ambiguous)" } else { "" }))
        .collect();
    each.join(", ")
}

/// The commands of `plan` at `amplitude` with the longest hold (from the
/// shape's first, cut by 0.7 each time) that keeps every drawn rig within
/// [`ENVELOPE_M`] of its start; with that hold and the largest travel.
fn within_envelope(plan: &Plan, amplitude: f64, rigs: &[(String, &'static str, Profile)], ts: f64, seed: u64) -> Result<(Vec<f64>, f64, f64), String> {
    let mut hold_s = first_hold_s(plan.shape);
    for _ in 0..8 {
        let u = commands(plan.shape, amplitude, hold_s, plan.seconds, ts);
        let travel = rigs.iter().map(|(_, _, rig)| simulate(rig, &u, plan.theta0_rad, seed).map_or(f64::INFINITY, |l| travel_m(&l))).fold(0.0, f64::max);
        if travel <= ENVELOPE_M {
            return Ok((u, hold_s, travel));
        }
        hold_s *= 0.7;
    }
    Err(format!("no hold keeps the cart within {ENVELOPE_M} m of its start at pulses of {amplitude:.2} (the drawn rigs slide too far)"))
}

/// The largest distance of the cart from its start in a log, m.
pub fn travel_m(log: &Log) -> f64 {
    let x0 = log.x_m.first().copied().unwrap_or(0.0);
    log.x_m.iter().fold(0.0f64, |m, x| m.max((x - x0).abs()))
}

/// `rig`'s measured-like log of the commands `u` (noise on).
fn simulate(rig: &Profile, u: &[f64], theta0_rad: f64, seed: u64) -> Option<Log> {
    let truth = truth_profile(rig, &[]).ok()?;
    feedforward(&truth, u, theta0_rad, seed).ok()
}

/// Diagnoses `rig`'s log of the schedule against `nominal`: passed if it
/// names `expected` (and only it) with no ambiguity.
fn check_one(u: &[f64], theta0_rad: f64, drawn: &str, expected: &'static str, rig: &Profile, nominal: &Profile, seed: u64) -> Check {
    let Some(log) = simulate(rig, u, theta0_rad, seed) else {
        return Check { drawn: drawn.into(), expected, named: vec![], ambiguous: false, travel_m: f64::NAN, passed: false };
    };
    let travel = travel_m(&log);
    let d = diagnose(log, nominal, None, &Options::default());
    let named: Vec<String> = d.outcome.named.iter().map(|e| e.name.clone()).collect();
    let ambiguous = !d.outcome.ambiguous.is_empty();
    let passed = named == [expected] && !ambiguous;
    Check { drawn: drawn.into(), expected, named, ambiguous, travel_m: travel, passed }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_look_alike_pair_gets_its_separating_experiment_as_one_step() {
        for &(a, b, text) in LOOK_ALIKES {
            let steps = design(&[b, a], 20.0);
            assert_eq!(steps.len(), 1, "{a:?} {b:?}");
            assert_eq!(steps[0].effects, vec![a.name(), b.name()]);
            assert_eq!(steps[0].experiment, text);
        }
    }

    #[test]
    fn every_catalog_effect_gets_a_step_and_repeats_are_dropped() {
        for &id in EffectId::ALL {
            let steps = design(&[id, id], 20.0);
            assert_eq!(steps.len(), 1, "{id:?}");
            assert_eq!(steps[0].effects, vec![id.name()]);
            assert!(!steps[0].experiment.is_empty());
        }
    }

    /// Every pattern is feedforward and cancels: its commands sum to zero
    /// (each part has its negative), it starts and ends at rest, and the
    /// coast-downs are exactly zero between their pulses.
    #[test]
    fn every_shape_cancels_and_rests_at_both_ends() {
        let ts = 0.005;
        for shape in [Shape::CoastDowns, Shape::Ramps, Shape::PairedPrbs, Shape::Rest] {
            let u = commands(shape, 7.0, first_hold_s(shape), 20.0, ts);
            assert_eq!(u.len(), 4000, "{shape:?}");
            assert!(u[..100].iter().chain(&u[3900..]).all(|v| *v == 0.0), "{shape:?}: not at rest at the ends");
            let sum: f64 = u.iter().sum::<f64>() * ts;
            assert!(sum.abs() < 1.0, "{shape:?}: net impulse {sum} A s");
        }
        let cd = commands(Shape::CoastDowns, 7.0, 0.3, 20.0, ts);
        let zero = cd.iter().filter(|v| **v == 0.0).count() as f64 / cd.len() as f64;
        assert!(zero > 0.6, "zero command in {:.0} % of the samples", 100.0 * zero);
        assert_eq!(cd.iter().fold(0.0f64, |m, v| m.max(v.abs())), 1.5 * 7.0);
    }

    /// The drawn rigs of a pair: a missing member at its catalog value, one
    /// on at 1.5 times its value (a whole number one sample more).
    #[test]
    fn rigs_are_drawn_at_plausible_sizes() {
        let mut nominal = Profile::report_rig();
        nominal.set_on(EffectId::Coulomb, false);
        let rigs = drawn_rigs(&nominal, &["coulomb", "dead_zone", "delay"]);
        assert_eq!(rigs.len(), 3);
        assert!((rigs[0].2.value(EffectId::Coulomb, "coulomb_n") - 11.206).abs() < 1e-9, "{}", rigs[0].0);
        assert!(rigs[0].2.value(EffectId::Stiction, "breakaway_n") >= 11.206, "breakaway lifted with it");
        assert!((rigs[1].2.value(EffectId::DeadZone, "dead_zone_current_a") - 2.51).abs() < 1e-9, "{}", rigs[1].0);
        assert_eq!(rigs[2].2.value(EffectId::Delay, "command_delay_samples"), 2.0);
        // The pulses break the stiffest drawn rig free with the margin.
        let a = BREAKAWAY_MARGIN * rigs.iter().map(|r| breakaway_command(&r.2)).fold(0.0, f64::max);
        assert!(a > 11.206 / 2.277 * 1.4, "pulse {a} A");
    }
}
