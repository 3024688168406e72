//! Look-alike effects: pairs one log may not tell apart (Coulomb friction
//! and a dead zone both take a constant off the drive force; a delay and an
//! amplifier lag both make the cart answer late).
//!
//! When the best candidate of a round has a significant look-alike, the two
//! are fitted jointly. If the pair explains clearly more than the best one
//! alone, the data separate them, and the joint fit says which one moved:
//! the one left at its value is not the missing effect. If the pair adds
//! nothing and the look-alike alone fits about as well, the log cannot
//! separate them: the loop names the better one and reports the pair as
//! ambiguous, with the experiment that would separate them. When both are
//! needed, the better one is named at its value in the joint fit, not at
//! its single fit, where it has absorbed its partner.

use env_core::{EffectId, Profile};
use serde::Serialize;

use crate::candidates::{Candidate, Scale};
use crate::experiment::{gap, score, Experiment};
use crate::fit::CandidateResult;

use crate::optimize::{minimize_1d, minimize_joint, Range1};

/// The pairs, with the experiment that separates them.
pub const LOOK_ALIKES: &[(EffectId, EffectId, &str)] = &[
    (EffectId::Coulomb, EffectId::DeadZone, "a coast-down (a pulse, then zero command while the cart slides: Coulomb friction acts at u = 0, a dead zone does not), or ramps started from rest and from motion"),
    (EffectId::Stiction, EffectId::DeadZone, "slow ramps from rest and from motion: stiction acts only on a cart at rest, a dead zone at any speed"),
    (EffectId::Delay, EffectId::AmpLag, "a chirp to 10 Hz or 10 ms pulses: a delay shifts every frequency by the same time, a lag attenuates the fast ones"),
    (EffectId::Viscous, EffectId::BackEmf, "the same steady speeds in current drive (the current loop removes back-EMF), or voltage drive at two supply levels"),
    (EffectId::PivotDamping, EffectId::PivotCoulomb, "free swings of the hanging pendulum from a small and a large amplitude: a viscous pivot torque shrinks the swing by a fixed ratio per period, a dry one by a fixed angle"),
];

/// A pair the log could not separate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ambiguity {
    pub effects: [String; 2],
    /// The one the loop named (the better single fit).
    pub named: String,
    pub why: String,
    /// The experiment that would separate them.
    pub experiment: String,
}

/// The look-alikes of `id`, with their separating experiments.
fn partner(id: EffectId) -> impl Iterator<Item = (EffectId, &'static str)> {
    LOOK_ALIKES.iter().filter_map(move |&(a, b, e)| {
        if a == id {
            Some((b, e))
        } else if b == id {
            Some((a, e))
        } else {
            None
        }
    })
}

/// Whether `a` and `b` are a look-alike pair.
pub fn are_look_alikes(a: EffectId, b: EffectId) -> bool {
    partner(a).any(|(id, _)| id == b)
}

/// A pair whose gap is below this share of the better single's explains
/// something neither does alone: both are needed.
pub const SEPARATES_RATIO: f64 = 0.7;
/// Singles whose gaps are within this factor of each other fit about as
/// well: the log does not tell them apart, unless their held-out gains do
/// (see [`GAIN_SHARE`]).
pub const SAME_FIT_RATIO: f64 = 1.5;
/// Singles whose held-out gains differ by this share of the larger one are
/// told apart by it. Why: near the noise floor (balancing logs) every gap
/// is mostly noise, so two gaps fall within [`SAME_FIT_RATIO`] of each other
/// whatever the data say: a delay one sample long gained 7.3 % held out and
/// its stand-in `amp_lag` 4.2 %, with gaps 0.0263 and 0.0264 over a floor
/// of 0.0262. The held-out gains are cross-validated, so a stand-in that
/// only fits the fitting fold gains less there.
pub const GAIN_SHARE: f64 = 1.0 / 3.0;

/// One fitted candidate: its candidate, its fitted value and its held-out
/// gain (RMS reduction, fraction).
pub struct Fitted<'a> {
    pub c: &'a Candidate,
    pub value: f64,
    pub gain: f64,
}

/// What [`decide`] found for a best candidate and its look-alike.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Try the look-alike first.
    pub b_first: bool,
    /// For the round's record.
    pub why: String,
    /// Both are needed: the best candidate's value in the joint fit, to name
    /// it at. At its single fit it has absorbed its partner (Coulomb 7.57 N
    /// for 5.29 N and a 1 A dead zone), so the partner alone would find
    /// nothing left to explain in the next round.
    pub a_joint: Option<f64>,
}

/// The decision for the best candidate `a` given a significant look-alike
/// `b`; an ambiguity is pushed when the data cannot tell. `None`: not a pair.
pub fn decide(exp: &dyn Experiment, profile: &Profile, a: &Fitted, b: &Fitted, ambiguous: &mut Vec<Ambiguity>) -> Option<Decision> {
    let (_, experiment) = partner(a.c.id).find(|(id, _)| *id == b.c.id)?;
    // Judged on the reported gap (one free run for an open-loop log): the
    // fitting cost of restarted segments is floored by the noise and
    // compresses the difference between a right and a stand-in effect.
    let gap_of = |p: Option<Profile>| p.map_or(f64::INFINITY, |p| gap(exp, &p).total());
    let (ja, jb) = joint(exp, profile, a, b);
    let gap_a = polished_gap(exp, profile, a);
    let gap_b = polished_gap(exp, profile, b);
    let gap_j = gap_of(a.c.apply(profile, ja).and_then(|p| b.c.apply(&p, jb)));
    let (na, nb) = (a.c.id.name(), b.c.id.name());
    let gaps = format!("alone, {na} leaves a gap of {gap_a:.4} and {nb} {gap_b:.4}; together {gap_j:.4}");
    if gap_j < SEPARATES_RATIO * gap_a.min(gap_b) {
        // Both are needed: the better one now, its partner in a later round.
        let why = format!("look-alikes {na} and {nb} both needed ({gaps}); {na} named at its joint value {ja:.4}");
        return Some(Decision { b_first: false, why, a_joint: Some(ja) });
    }
    if gap_a.max(gap_b) >= SAME_FIT_RATIO * gap_a.min(gap_b) {
        // One suffices, and the data say which.
        let (first, other) = if gap_b < gap_a { (nb, na) } else { (na, nb) };
        return Some(Decision { b_first: gap_b < gap_a, why: format!("look-alikes: {first} named, not {other} ({gaps})"), a_joint: None });
    }
    if (a.gain - b.gain).abs() >= GAIN_SHARE * a.gain.max(b.gain) {
        // The gaps are alike, the held-out gains are not: one suffices.
        let b_first = b.gain > a.gain;
        let (first, other) = if b_first { (nb, na) } else { (na, nb) };
        let why = format!(
            "look-alikes: {first} named, not {other} (held-out gains {:.1} % and {:.1} %; {gaps})",
            100.0 * a.gain.max(b.gain),
            100.0 * a.gain.min(b.gain)
        );
        return Some(Decision { b_first, why, a_joint: None });
    }
    // Tie-break: a missing effect before a refit of a value the profile
    // took from a measurement (the report's eq. 47 friction).
    let b_first = a.c.refit_from.is_some() && b.c.refit_from.is_none();
    ambiguous.push(Ambiguity {
        effects: [a.c.id.name().into(), b.c.id.name().into()],
        named: if b_first { b.c.id.name() } else { a.c.id.name() }.into(),
        why: format!(
            "each alone leaves a gap of {gap_a:.4} ({}) and {gap_b:.4} ({}), the two together {gap_j:.4}: this log cannot tell them apart",
            a.c.id.name(),
            b.c.id.name()
        ),
        experiment: experiment.into(),
    });
    Some(Decision { b_first, why: format!("look-alikes {na} and {nb} not separated by this log ({gaps})"), a_joint: None })
}

/// The ambiguity of a named effect `named` with a look-alike that no joint
/// fit decided: in the round `named` won (`results`), the partner's single
/// fit was supported (the BIC prefers it) and gained within
/// [`GAIN_SHARE`] of the named one's held-out gain, but was short of the
/// naming rule, so [`decide`] never saw it; and it was not named later
/// (`finally_named`). Why: with gains alike on both sides of the rule (a
/// Coulomb level at 11 %, a dead zone at 8 %) the better one was named
/// alone, its partner's share absorbed into it (issue 36, item 5: Coulomb
/// at 7.51 N for 5.29 N and a 1 A dead zone), and nothing said the log
/// could not tell them apart.
pub fn undecided_partners(named: &CandidateResult, results: &[CandidateResult], finally_named: &[&str]) -> Vec<Ambiguity> {
    let Some(a) = EffectId::from_name(&named.name) else { return vec![] };
    partner(a)
        .filter_map(|(b, experiment)| {
            let r = results.iter().find(|r| r.name == b.name())?;
            let alike = r.bic_delta > 0.0 && r.gain > 0.0 && r.gain >= (1.0 - GAIN_SHARE) * named.gain;
            (alike && !r.significant && !finally_named.contains(&b.name())).then(|| Ambiguity {
                effects: [a.name().into(), b.name().into()],
                named: a.name().into(),
                why: format!(
                    "alone, {} gains {:.1} % and {} {:.1} % ({}), within a third of each other; {} is short of the naming rule, so no joint fit decided between them, and {} may have absorbed it",
                    a.name(),
                    100.0 * named.gain,
                    b.name(),
                    100.0 * r.gain,
                    if r.held_out { "held out" } else { "in sample" },
                    b.name(),
                    a.name()
                ),
                experiment: experiment.into(),
            })
        })
        .collect()
}

/// Share of a candidate's search range the single fit is polished over.
pub const POLISH_SHARE: f64 = 0.03;

/// The gap of a single candidate, minimized near its fitted value: a free
/// run with stick-slip is so sensitive (a dead zone 0.1 % off doubles the
/// gap of a 30 s log) that the fitted value's gap alone would decide a
/// pair by the fit's last digit.
fn polished_gap(exp: &dyn Experiment, profile: &Profile, f: &Fitted) -> f64 {
    let gap_at = |v: f64| f.c.apply(profile, v).map_or(f64::INFINITY, |p| gap(exp, &p).total());
    if f.c.scale == Scale::Integer {
        return gap_at(f.value);
    }
    // A share of the segment the value lies in, not of the whole range: a
    // Coulomb level's polish stays as narrow as when it was capped at the breakaway.
    let (low, high) = f.c.segment_of(f.value);
    let half = POLISH_SHARE * (high - low);
    let range = Range1 { low: (f.value - half).max(f.c.low), high: (f.value + half).min(f.c.high), scale: Scale::Linear };
    minimize_1d(&gap_at, range).cost.min(gap_at(f.value))
}

/// The whole values a joint fit tries for a whole-number candidate (a
/// delay): every one from its start (the profile's value, or its range's
/// low end) to its single fit, and one below the fit. Why: fitted alone, a
/// delay absorbs its partner's lag and comes out long (3 samples for 2 and
/// a 6 ms lag); the joint fit must reach the value below it, not only the
/// fit and the start.
fn joint_whole_values(f: &Fitted) -> Vec<f64> {
    let start = f.c.refit_from.unwrap_or(f.c.low);
    let low = start.min(f.value - 1.0).max(f.c.low);
    let high = start.max(f.value);
    let mut v: Vec<f64> = (low as i64..=high as i64).map(|k| k as f64).collect();
    // The single fit and the start first, as before: ties keep them.
    v.sort_by_key(|x| (*x != f.value, *x != start));
    v
}

/// The pair fitted together on the fitting cost: Nelder-Mead for two
/// continuous parameters from each single fit (the other at its neutral
/// value), the better end kept; for a whole-number one, each of its
/// fitted and neutral values with the other fitted in 1-D.
fn joint(exp: &dyn Experiment, profile: &Profile, a: &Fitted, b: &Fitted) -> (f64, f64) {
    let both = |va: f64, vb: f64| -> f64 {
        let p = a.c.apply(profile, va).and_then(|p| b.c.apply(&p, vb));
        p.map_or(1e300, |p| {
            let c = score(exp, &p).all().cost();
            if c.is_finite() { c } else { 1e300 }
        })
    };
    let range = |c: &Candidate| Range1 { low: c.low, high: c.high, scale: c.scale };
    let b0 = b.c.refit_from.unwrap_or(b.c.low);
    let a0 = a.c.refit_from.unwrap_or(a.c.low);
    if a.c.scale == Scale::Integer || b.c.scale == Scale::Integer {
        let a_int = a.c.scale == Scale::Integer;
        let (int, other) = if a_int { (a, b.c) } else { (b, a.c) };
        let mut best = (a.value, b0, f64::INFINITY);
        let int_vals = joint_whole_values(int);
        for iv in int_vals {
            let m = minimize_1d(&|ov| if a_int { both(iv, ov) } else { both(ov, iv) }, range(other));
            if m.cost < best.2 {
                best = if a_int { (iv, m.value, m.cost) } else { (m.value, iv, m.cost) };
            }
        }
        return (best.0, best.1);
    }
    let f = |v: &[f64]| both(v[0], v[1]);
    let ranges = [range(a.c), range(b.c)];
    let (va, ca) = minimize_joint(&f, &ranges, &[a.value, b0], 60);
    let (vb, cb) = minimize_joint(&f, &ranges, &[a0, b.value], 60);
    let v = if ca <= cb { va } else { vb };
    (v[0], v[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(name: &str, gain: f64, significant: bool) -> CandidateResult {
        CandidateResult {
            name: name.into(),
            param: String::new(),
            value: 0.0,
            gain,
            in_sample_gain: gain,
            held_out: true,
            bic_delta: if gain > 0.0 { 100.0 } else { -9.0 },
            significant,
            evaluations: 0,
            refit_from: None,
            at_bound: None,
        }
    }

    #[test]
    fn a_partner_alike_but_short_of_the_rule_is_reported_ambiguous() {
        // Coulomb named at 11 %, the dead zone 8 % (within a third), not significant: ambiguous.
        let (c, dz) = (result("coulomb", 0.11, true), result("dead_zone", 0.08, false));
        let a = undecided_partners(&c, &[c.clone(), dz.clone()], &["coulomb"]);
        assert_eq!(a.len(), 1);
        assert_eq!(a[0].effects, ["coulomb".to_string(), "dead_zone".to_string()]);
        assert_eq!(a[0].named, "coulomb");
        assert!(a[0].experiment.contains("coast-down"), "{}", a[0].experiment);
        // Named later after all, or far below the named one's gain, or decided (significant): not ambiguous.
        assert!(undecided_partners(&c, &[c.clone(), dz.clone()], &["coulomb", "dead_zone"]).is_empty());
        assert!(undecided_partners(&c, &[c.clone(), result("dead_zone", 0.05, false)], &["coulomb"]).is_empty());
        assert!(undecided_partners(&c, &[c.clone(), result("dead_zone", 0.10, true)], &["coulomb"]).is_empty());
        // Not a look-alike pair.
        assert!(undecided_partners(&c, &[c.clone(), result("viscous", 0.09, false)], &["coulomb"]).is_empty());
    }
}
