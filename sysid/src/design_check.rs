//! A designed run checked before it is written: it keeps the cart inside a
//! stated safety envelope, and for a look-alike pair it separates them.
//!
//! How: the run is simulated on rigs drawn from the nominal model (the
//! nominal itself, and one rig per member of the pair, the member added or
//! moved to a plausible size, [`member_value`]), with sensor noise and
//! quantization on. A run that takes the cart past [`ENVELOPE_SHARE`] of
//! the soft limit on any of them is made gentler (shorter, smaller pulses,
//! [`crate::schedule::GENTLENESS`]); one that cannot be is refused. Each
//! member's log is then diagnosed against the nominal: the design passes
//! when each names its own member, near its value, and not the other, with
//! no ambiguity left. A design that fails is not written, and the message
//! says which rig it failed on and what was named there.
//!
//! Why check on simulated rigs: the design exists to tell the pair apart on
//! the real rig, whatever member it turns out to have. If the diagnosis
//! cannot tell them apart on the model's own rigs, it will not on the real
//! one.

use std::f64::consts::PI;

use env_core::effects::kinds;
use env_core::{EffectId, Profile};
use serde::Serialize;

use crate::candidates::main_key;
use crate::design::{DesignStep, Plan};
use crate::options::Options;
use crate::schedule::{breakaway_command, dead_zone_command, GENTLENESS};
use crate::synth::{synthesize_feedforward, truth_profile, Hidden};
use crate::workflow::diagnose;

/// A designed run keeps the cart, on every checked rig, within this share
/// of the soft limit (of the rail's half length without one).
pub const ENVELOPE_SHARE: f64 = 0.5;
/// Stop the run by hand past this share of the soft limit: between where
/// the checked runs went and where the rig's own switch acts.
pub const STOP_SHARE: f64 = 0.75;
/// A present member is checked at this multiple of its nominal value: within
/// the pulses' margin over the breakaway ([`crate::schedule::BREAKAWAY_MARGIN`]).
pub const REFIT_FACTOR: f64 = 1.3;
/// A member's fitted value is "near" its value within this fraction.
pub const VALUE_TOLERANCE: f64 = 0.25;

/// Where the cart may go in a designed run, and when a person must stop it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Envelope {
    /// The farthest the cart went in the checked simulated runs, m.
    pub simulated_max_abs_x_m: f64,
    /// Stop the run (emergency stop) if the cart passes this, m.
    pub stop_beyond_m: f64,
    /// The rig's soft limit (or the rail's half length), m.
    pub soft_limit_m: f64,
    /// The farthest the pendulum swung from hanging in the checked runs, rad.
    pub simulated_max_swing_rad: f64,
    /// Stop the run if the pendulum swings farther than this from hanging, rad.
    pub stop_swing_rad: f64,
    /// The largest command of the run, and the amplifier's limit (A or V).
    pub max_abs_command: f64,
    pub amplifier_limit: f64,
}

/// One member of a pair, simulated and diagnosed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MemberCheck {
    pub effect: String,
    pub param: String,
    /// The member's value on its simulated rig, and the nominal's (None: off).
    pub value: f64,
    pub nominal: Option<f64>,
    /// What the diagnosis of its log named, with the member's fitted value.
    pub named: Vec<String>,
    pub fitted: Option<f64>,
    pub ambiguous: bool,
    pub separated: bool,
}

/// A plan that passed: the run to write, its envelope, and the checks.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked {
    pub plan: Plan,
    pub envelope: Envelope,
    pub members: Vec<MemberCheck>,
}

/// The rig's soft limit, or the rail's half length without one.
fn soft_limit_m(nominal: &Profile) -> f64 {
    let soft = nominal.params::<kinds::SoftLimit>().soft_limit_m;
    if soft.is_finite() { soft } else { nominal.rig_constants().rail_half_length_m }
}

/// The plausible size a member of a pair is checked at: a missing one is
/// added at a size the designed run must show (a Coulomb level just under
/// the breakaway, a dead zone of 0.4 x the breakaway command, a delay one
/// sample longer, the sizes the separating experiments are tested from), a
/// present one is moved by [`REFIT_FACTOR`] (a refit). Friction stays under
/// the breakaway margin the pulses are sized from.
pub fn member_value(id: EffectId, nominal: &Profile) -> f64 {
    use EffectId::*;
    let key = main_key(id, nominal.actuation);
    // on at 0 (the report rig's dead zone) is absent: there is nothing to refit
    let now = nominal.is_on(id).then(|| nominal.value(id, key)).filter(|v| *v > 0.0);
    let breakaway_n = nominal.params::<kinds::Stiction>().breakaway_n;
    match (id, now) {
        (Delay, Some(d)) => d + 1.0,
        (Delay, None) => 1.0,
        (Coulomb, None) if breakaway_n > 0.0 => 0.9 * breakaway_n,
        (DeadZone, None) => 0.4 * (breakaway_command(nominal) - dead_zone_command(nominal)),
        (AmpLag, None) => 0.004,
        (PivotDamping, None) => 0.003,
        (PivotCoulomb, None) => 0.002,
        (_, Some(v)) if v > 0.0 => REFIT_FACTOR * v,
        _ => id.spec().params.iter().find(|p| p.key == key).map_or(0.0, |p| p.default),
    }
}

/// The nominal with member `id` at `value` (a breakaway lifted above a
/// Coulomb level that passes it), sensor noise and quantization on.
fn member_rig(nominal: &Profile, id: EffectId, value: f64) -> Result<Profile, String> {
    let key = main_key(id, nominal.actuation);
    let mut hidden = vec![Hidden { id, params: vec![(key.to_string(), value)] }];
    if id == EffectId::Coulomb && nominal.is_on(EffectId::Stiction) {
        let breakaway_n = nominal.params::<kinds::Stiction>().breakaway_n.max(1.08 * value);
        hidden.push(Hidden { id: EffectId::Stiction, params: vec![("breakaway_n".into(), breakaway_n)] });
    }
    let mut p = nominal.clone();
    for h in hidden.iter().rev() {
        h.apply(&mut p).map_err(|e| format!("{} at {value}: {e}", id.name()))?;
    }
    truth_profile(&p, &[]).map_err(|e| e.to_string())
}

/// The rigs a step is simulated on: the nominal, then one per member (a
/// single effect's step: the nominal alone).
fn rigs(step: &DesignStep, nominal: &Profile) -> Result<Vec<(Option<(EffectId, f64)>, Profile)>, String> {
    let mut out = vec![(None, truth_profile(nominal, &[]).map_err(|e| e.to_string())?)];
    if step.ids.len() == 2 {
        for &id in &step.ids {
            let v = member_value(id, nominal);
            out.push((Some((id, v)), member_rig(nominal, id, v)?));
        }
    }
    Ok(out)
}

/// Farthest cart position and pendulum swing from hanging of `plan` on each rig.
fn reach(plan: &Plan, rigs: &[(Option<(EffectId, f64)>, Profile)], seed: u64) -> Result<(f64, f64, Vec<crate::data::Log>), String> {
    let (mut x, mut swing, mut logs) = (0.0f64, 0.0f64, Vec::new());
    for (_, rig) in rigs {
        let log = synthesize_feedforward(rig, &plan.commands, plan.theta0_rad, seed).map_err(|e| e.to_string())?;
        x = log.x_m.iter().fold(x, |m, v| m.max(v.abs()));
        swing = log.theta_rad.iter().fold(swing, |m, th| m.max(hanging_distance(*th)));
        logs.push(log);
    }
    Ok((x, swing, logs))
}

/// Distance of `theta` from hanging (pi), rad, in [0, pi].
fn hanging_distance(theta_rad: f64) -> f64 {
    let d = (theta_rad - PI).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

/// Checks `step`'s plan on `nominal` (seed `seed` for the sensors' noise):
/// the gentlest change that keeps the envelope, then the pair's separation.
/// `Ok(None)`: the step has no single run to check.
pub fn settle(step: &DesignStep, nominal: &Profile, seed: u64) -> Result<Option<Checked>, String> {
    let Some(first) = step.plan.as_ref() else { return Ok(None) };
    let rigs = rigs(step, nominal)?;
    let soft = soft_limit_m(nominal);
    let mut tried = Vec::new();
    for g in GENTLENESS {
        let plan = first.with_gentleness(nominal, g);
        let (x, swing, logs) = reach(&plan, &rigs, seed)?;
        if x > ENVELOPE_SHARE * soft {
            tried.push(format!("{:.3} m with {} s pulses (spread {})", x, g.pulse_s, g.spread));
            if plan.silent {
                break;
            }
            continue;
        }
        let envelope = Envelope {
            simulated_max_abs_x_m: x,
            stop_beyond_m: STOP_SHARE * soft,
            soft_limit_m: soft,
            simulated_max_swing_rad: swing,
            stop_swing_rad: (1.5 * swing).max(swing + 0.2).min(PI / 2.0),
            max_abs_command: plan.commands.iter().fold(0.0f64, |m, u| m.max(u.abs())),
            amplifier_limit: crate::schedule::amplifier_limit(nominal),
        };
        let members = separation(step, nominal, &rigs, logs)?;
        return Ok(Some(Checked { plan, envelope, members }));
    }
    Err(format!(
        "{}: no schedule keeps the cart within {:.3} m ({} of the {soft} m soft limit) on the model's rigs; the cart reached {}. Pulses that break the cart free need more travel than that: check the model's soft limit (effects.soft_limit)",
        step.effects.join(" + "), ENVELOPE_SHARE * soft, ENVELOPE_SHARE, tried.join(", ")
    ))
}

/// Each member's log diagnosed against the nominal; an error names the
/// member whose log did not come out as that member.
fn separation(step: &DesignStep, nominal: &Profile, rigs: &[(Option<(EffectId, f64)>, Profile)], logs: Vec<crate::data::Log>) -> Result<Vec<MemberCheck>, String> {
    let mut out = Vec::new();
    for ((member, _), log) in rigs.iter().zip(logs) {
        let Some((id, value)) = *member else { continue };
        let other = step.ids.iter().copied().find(|o| *o != id).expect("a pair");
        let d = diagnose(log, nominal, None, &Options::default());
        let key = main_key(id, nominal.actuation);
        let named: Vec<String> = d.outcome.named.iter().map(|e| e.name.clone()).collect();
        let fitted = d.outcome.named.iter().find(|e| e.name == id.name()).and_then(|e| e.params.get(key).copied());
        let ambiguous = d.outcome.ambiguous.iter().any(|a| a.effects.iter().any(|e| e == id.name() || e == other.name()));
        let near = fitted.is_some_and(|f| (f - value).abs() <= VALUE_TOLERANCE * value.abs() + 1e-12);
        let separated = near && !named.iter().any(|n| n == other.name()) && !ambiguous;
        out.push(MemberCheck {
            effect: id.name().into(),
            param: key.into(),
            value,
            nominal: nominal.is_on(id).then(|| nominal.value(id, key)),
            named: named.clone(),
            fitted,
            ambiguous,
            separated,
        });
        if !separated {
            return Err(format!(
                "{}: the designed run does not separate them on the model: on a rig with {} = {value:.4} the diagnosis named [{}]{}{}; not written. A longer run (--seconds) may",
                step.effects.join(" + "), key, named.join(", "),
                fitted.map_or(String::new(), |f| format!(", {key} fitted {f:.4}")),
                if ambiguous { ", and reported the pair ambiguous" } else { "" }
            ));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn members_are_drawn_under_the_breakaway_or_refitted() {
        let mut p = Profile::report_rig();
        p.set_on(EffectId::Coulomb, false);
        assert!((member_value(EffectId::Coulomb, &p) - 0.9 * 5.715).abs() < 1e-9);
        let rig = Profile::report_rig();
        assert!((member_value(EffectId::DeadZone, &rig) - 0.4 * 5.715 / (0.0592 / 0.026)).abs() < 0.01);
        let on = rig.value(EffectId::Coulomb, "coulomb_n");
        assert!((member_value(EffectId::Coulomb, &rig) - REFIT_FACTOR * on).abs() < 1e-9);
        assert_eq!(member_value(EffectId::Delay, &rig), rig.value(EffectId::Delay, "command_delay_samples") + 1.0);
        // a Coulomb level past the breakaway lifts it: the rig stays a valid profile
        let r = member_rig(&rig, EffectId::Coulomb, 1.5 * on).unwrap();
        assert!(r.values::<kinds::Stiction>().breakaway_n >= 1.5 * on);
    }

    #[test]
    fn the_hanging_distance_wraps() {
        assert!(hanging_distance(PI).abs() < 1e-12);
        assert!((hanging_distance(PI - 0.3) - 0.3).abs() < 1e-12);
        assert!((hanging_distance(-PI + 0.2) - 0.2).abs() < 1e-12);
        assert!((hanging_distance(0.0) - PI).abs() < 1e-12);
    }
}
