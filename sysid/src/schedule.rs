//! The command sequences of designed experiments: pure feedforward, sized
//! from the nominal model's breakaway.
//!
//! Why pure feedforward: a designed run is what the user sends the rig. A
//! command column made on the simulated cart with a centering term baked in
//! (`-k x` of the *simulated* x) is neither open loop nor the loop it came
//! from once it runs on a cart that moves differently: only 2.5 % of such a
//! Coulomb / dead-zone design's coasts were exactly zero command, so the
//! log held no coast-down to separate the pair. Here every value is fixed
//! before the run, and the coasts are zero.
//!
//! Why sized from the breakaway: pulses of 2 A and 3 A do not break the
//! report's cart free (5.7 N is 2.5 A), so the first half of such a run
//! shows nothing. The smallest pulse here is [`BREAKAWAY_MARGIN`] times the
//! command that breaks the nominal's cart free, plus its dead zone.

use env_core::actuator::Drive;
use env_core::effects::kinds;
use env_core::{Actuation, EffectId, Profile};

use crate::synth::{excitation, Excitation};

/// The smallest pulse over the command that just breaks the nominal's cart
/// free (room for a breakaway or dead zone half as large again as the
/// nominal's: the pair's plausible range).
pub const BREAKAWAY_MARGIN: f64 = 1.5;
/// Pulse sizes, as multiples of the smallest: a dead zone removes the same
/// command from each, Coulomb friction the same force, so several sizes
/// tell them apart.
pub const PULSE_LEVELS: [f64; 4] = [1.0, 1.3, 1.6, 2.0];
/// The largest command, as a share of the amplifier's limit.
pub const AMPLIFIER_SHARE: f64 = 0.8;
/// Zero command after each pulse, s: the cart coasts to rest (a coast-down
/// decelerates by Coulomb friction; a dead zone does nothing there).
pub const COAST_S: f64 = 0.8;
/// Rest at the start and end of a run, s.
pub const REST_S: f64 = 0.5;

/// The command (A, or V at rest on the voltage drive) that just breaks the
/// nominal's cart free: its breakaway force (Coulomb's without stiction; the
/// catalog's typical breakaway without either) through the drive's gain,
/// plus its dead zone.
pub fn breakaway_command(nominal: &Profile) -> f64 {
    let stiction = nominal.params::<kinds::Stiction>().breakaway_n;
    let coulomb = nominal.params::<kinds::Coulomb>().coulomb_n;
    let mut force_n = stiction.max(coulomb);
    if force_n <= 0.0 {
        force_n = EffectId::Stiction.spec().params[0].default;
    }
    force_n / Drive::from_profile(nominal).gain_n_per_unit + dead_zone_command(nominal)
}

/// The nominal's dead zone in its drive's command units (0 when off).
pub fn dead_zone_command(nominal: &Profile) -> f64 {
    let dz = nominal.params::<kinds::DeadZone>();
    match nominal.actuation {
        Actuation::Voltage => dz.dead_zone_voltage_v,
        _ => dz.dead_zone_current_a,
    }
}

/// The amplifier's limit in command units: the saturation's value as set
/// (whether or not the model has it on: the rig's amplifier has one).
pub fn amplifier_limit(nominal: &Profile) -> f64 {
    let s = nominal.values::<kinds::Saturation>();
    match nominal.actuation {
        Actuation::Voltage => s.max_voltage_v,
        _ => s.max_current_a,
    }
}

/// How gentle a schedule is: how long a pulse is held (a ramp lasts
/// [`RAMP_PER_PULSE`] times that), and how far the larger pulses reach
/// above the smallest (`spread` 1: [`PULSE_LEVELS`] as they are; 0: every
/// pulse the smallest). The smallest pulse never shrinks: below the
/// breakaway margin the run would show nothing. `design_check` tries
/// gentler ones when a run leaves the safety envelope.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gentleness {
    pub pulse_s: f64,
    pub spread: f64,
}

/// From the firmest to the gentlest.
pub const GENTLENESS: [Gentleness; 6] = [
    Gentleness { pulse_s: 0.3, spread: 1.0 },
    Gentleness { pulse_s: 0.2, spread: 1.0 },
    Gentleness { pulse_s: 0.15, spread: 0.75 },
    Gentleness { pulse_s: 0.1, spread: 0.5 },
    Gentleness { pulse_s: 0.07, spread: 0.25 },
    Gentleness { pulse_s: 0.05, spread: 0.0 },
];

/// A ramp's rise (and fall) time over a pulse's hold time: 0.3 s pulses
/// go with ramps of 1 s up and 1 s down (the report's ramp experiments).
pub const RAMP_PER_PULSE: f64 = 1.0 / 0.3;

/// The smallest pulse of a schedule: [`BREAKAWAY_MARGIN`] over the
/// breakaway command, lowered so the largest ([`PULSE_LEVELS`]'s last)
/// stays within [`AMPLIFIER_SHARE`] of the amplifier's limit.
pub fn smallest_pulse(nominal: &Profile) -> f64 {
    let top = PULSE_LEVELS[PULSE_LEVELS.len() - 1];
    (BREAKAWAY_MARGIN * breakaway_command(nominal)).min(AMPLIFIER_SHARE * amplifier_limit(nominal) / top)
}

/// A level of [`PULSE_LEVELS`] at `spread`.
fn level(l: f64, spread: f64) -> f64 {
    1.0 + (l - 1.0) * spread
}

/// Pulses at each of [`PULSE_LEVELS`], positive then negative, each held
/// `g.pulse_s` and followed by [`COAST_S`] of zero command.
fn pulses(smallest: f64, g: Gentleness, ts: f64) -> Vec<f64> {
    let hold = |u: &mut Vec<f64>, v: f64, s: f64| u.extend(std::iter::repeat_n(v, (s / ts).round() as usize));
    let mut u = Vec::new();
    for l in PULSE_LEVELS {
        for sign in [1.0, -1.0] {
            hold(&mut u, sign * level(l, g.spread) * smallest, g.pulse_s);
            hold(&mut u, 0.0, COAST_S);
        }
    }
    u
}

/// Triangles from rest to `peak` and back, in the order +, -, -, + (the
/// cart's travel of the first pair is undone by the second), each pair
/// followed by [`COAST_S`] of zero command. Slow ramps from rest show the
/// breakaway (the cart starts when the force passes it) and a dead zone
/// (no force until the command passes it).
fn ramps(peak: f64, g: Gentleness, ts: f64) -> Vec<f64> {
    let n = (RAMP_PER_PULSE * g.pulse_s / ts).round().max(1.0) as usize;
    let mut u = Vec::new();
    for (i, sign) in [1.0, -1.0, -1.0, 1.0].into_iter().enumerate() {
        u.extend((0..n).map(|k| sign * peak * k as f64 / n as f64));
        u.extend((0..n).map(|k| sign * peak * (n - k) as f64 / n as f64));
        if i % 2 == 1 {
            u.extend(std::iter::repeat_n(0.0, (COAST_S / ts).round() as usize));
        }
    }
    u
}

/// `p` then `-p`: an inverse-repeat sequence. A PRBS has one more bit of one
/// sign than of the other, and the cart drifts with it (0.26 m over 30 s of
/// the report rig's); its inverse repeat sums to zero.
fn inverse_repeat(p: &[f64]) -> Vec<f64> {
    p.iter().copied().chain(p.iter().map(|v| -v)).collect()
}

/// Samples of `seconds` at the nominal's control period.
fn samples(nominal: &Profile, seconds: f64) -> usize {
    (seconds / nominal.rig_constants().control_period_s).round() as usize
}

/// No command for `seconds`: the free swing and hanging-at-rest experiments.
pub fn silence(nominal: &Profile, seconds: f64) -> Vec<f64> {
    vec![0.0; samples(nominal, seconds)]
}

/// The feedforward schedule of `kind` on `nominal`, `seconds` long at the
/// nominal's control period: rest, the pattern repeated, rest.
pub fn schedule(kind: Excitation, nominal: &Profile, seconds: f64, g: Gentleness) -> Vec<f64> {
    let ts = nominal.rig_constants().control_period_s;
    let n = samples(nominal, seconds);
    let rest = (REST_S / ts).round() as usize;
    let smallest = smallest_pulse(nominal);
    let pattern = match kind {
        Excitation::Steps => pulses(smallest, g, ts),
        Excitation::Ramps => ramps(level(PULSE_LEVELS[PULSE_LEVELS.len() - 1], g.spread) * smallest, g, ts),
        Excitation::Prbs => inverse_repeat(&excitation(kind, pattern_amplitude(kind, nominal), 5.0 + REST_S, ts)[rest..]),
        // a chirp keeps the cart moving one way for half its cycles, and drifts: the mix of a
        // designed run is the pulses, then the ramps (steady speeds, starts from rest, small commands)
        _ => [pulses(smallest, g, ts), ramps(level(PULSE_LEVELS[PULSE_LEVELS.len() - 1], g.spread) * smallest, g, ts)].concat(),
    };
    // whole patterns only (the ramps' travel is undone at a pattern's end), rest after them
    let body = n.saturating_sub(2 * rest);
    let whole = if body >= pattern.len() { body - body % pattern.len() } else { body };
    let mut u = vec![0.0; rest.min(n)];
    u.extend(pattern.iter().cycle().take(whole));
    u.resize(n, 0.0);
    u
}

/// The amplitude `excitation` is given for the PRBS: its bits (0.9 x
/// amplitude) at the breakaway margin, within [`AMPLIFIER_SHARE`] of the limit.
pub fn pattern_amplitude(kind: Excitation, nominal: &Profile) -> f64 {
    debug_assert_eq!(kind, Excitation::Prbs);
    (BREAKAWAY_MARGIN * breakaway_command(nominal) / 0.9).min(AMPLIFIER_SHARE * amplifier_limit(nominal) / 0.9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_rigs_pulses_start_above_its_breakaway_and_stay_inside_the_amplifier() {
        let p = Profile::report_rig();
        // 5.715 N through k_T / r = 0.0592 / 0.026 N/A: 2.51 A
        let b = breakaway_command(&p);
        assert!((b - 5.715 / (0.0592 / 0.026)).abs() < 0.02, "{b}");
        let u = schedule(Excitation::Steps, &p, 20.0, GENTLENESS[0]);
        let moving: Vec<f64> = u.iter().copied().filter(|v| *v != 0.0).collect();
        let smallest = moving.iter().fold(f64::INFINITY, |m, v| m.min(v.abs()));
        let largest = moving.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(smallest >= 1.4 * b && largest <= AMPLIFIER_SHARE * 12.0 + 1e-9, "{smallest} {largest}");
        // most of the run is exact zero command: rest and coasts
        let zeros = u.iter().filter(|v| **v == 0.0).count() as f64 / u.len() as f64;
        assert!(zeros > 0.6, "{zeros}");
        assert_eq!(u.len(), 4000);
        assert!(u[..100].iter().chain(&u[3900..]).all(|v| *v == 0.0));
    }

    #[test]
    fn a_nominal_without_friction_sizes_from_the_catalogs_breakaway_and_a_dead_zone_adds_to_it() {
        let mut p = Profile::report_rig();
        p.set_on(EffectId::Stiction, false);
        p.set_on(EffectId::Coulomb, false);
        let typical = EffectId::Stiction.spec().params[0].default / (0.0592 / 0.026);
        assert!((breakaway_command(&p) - typical).abs() < 1e-9);
        let mut q = Profile::report_rig();
        q.set_on(EffectId::DeadZone, true);
        q.set("effects.dead_zone.dead_zone_current_a", 1.0).unwrap();
        assert!((breakaway_command(&q) - breakaway_command(&Profile::report_rig()) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_voltage_drive_sizes_in_volts_through_the_armature() {
        let mut p = Profile::report_rig();
        p.actuation = Actuation::Voltage;
        let b = breakaway_command(&p);
        let r = p.rig_constants().armature_resistance_ohm;
        assert!((b - 5.715 / (0.0592 / (0.026 * r)) - dead_zone_command(&p)).abs() < 0.02, "{b}");
        assert!(pattern_amplitude(Excitation::Prbs, &p) * 0.9 <= AMPLIFIER_SHARE * amplifier_limit(&p) + 1e-9);
    }

    #[test]
    fn gentler_schedules_hold_their_pulses_shorter_and_smaller() {
        let p = Profile::report_rig();
        for kind in [Excitation::Steps, Excitation::Ramps, Excitation::Mix] {
            // the peak never grows, and the longest push (a pulse, or a ramp pair) shrinks
            let shape = |g| {
                let u = schedule(kind, &p, 20.0, g);
                let peak = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let longest = u.split(|v| *v == 0.0).map(|run| run.len()).max().unwrap_or(0);
                (peak, longest)
            };
            let e: Vec<(f64, usize)> = GENTLENESS.iter().map(|g| shape(*g)).collect();
            assert!(e.windows(2).all(|w| w[1].0 <= w[0].0 + 1e-12 && w[1].1 < w[0].1), "{kind:?} {e:?}");
            // the smallest pulse (a ramp's peak) stays at the breakaway margin
            let gentlest = schedule(kind, &p, 20.0, GENTLENESS[GENTLENESS.len() - 1]);
            let top = gentlest.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!((top - smallest_pulse(&p)).abs() < 1e-9, "{kind:?} {top}");
        }
        // ramps go +, -, -, +, the PRBS repeats inverted: each sums to zero (the cart's travel undone)
        for kind in [Excitation::Ramps, Excitation::Prbs, Excitation::Mix] {
            let r = schedule(kind, &p, 40.0, GENTLENESS[0]);
            assert!(r.iter().any(|v| *v != 0.0) && r.iter().sum::<f64>().abs() < 1e-6 * r.len() as f64, "{kind:?}");
        }
        assert!(silence(&p, 5.0).iter().all(|v| *v == 0.0) && silence(&p, 5.0).len() == 1000);
    }
}
