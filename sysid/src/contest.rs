//! Contenders: a round's candidates whose held-out gains are alike. Each
//! is added with the effects named before refitted jointly, and the one
//! leaving the lowest gap is named. A candidate is fitted alone, with the
//! named effects held at their values, so it can win a round by standing
//! in for what a joint refit of those effects corrects.

use std::collections::BTreeMap;

use env_core::{EffectId, Profile};

use crate::candidates::Candidate;
use crate::experiment::{gap, Experiment};
use crate::fit::{refit, CandidateResult};
use crate::lookalike::are_look_alikes;
use crate::options::Options;

/// Held-out gains within this share of the round's best make its
/// contenders: each is added with the named effects refitted jointly, and
/// the lowest gap is named. Why: a candidate fitted alone, the named ones
/// held at their values, can win by standing in for what a joint refit
/// corrects. A pivot's dry friction at 20 times its typical size gained
/// 6.4 % next to a rail viscous refit's 5.8 % (with a dead zone named
/// before); refitted with the dead zone, the viscous refit closed the gap and
/// the pivot friction left the rail's viscous friction still to find.
pub const CONTENDER_SHARE: f64 = 0.8;
/// At most this many contenders per round (each costs a joint refit).
const MAX_CONTENDERS: usize = 3;

/// How many of `order`'s leading candidates contend, given whether a
/// look-alike pair decided the front (its partner is out: [`crate::lookalike::decide`] chose
/// between the two) and whether a trial is refitted at all (with nothing
/// named and no calibration the single fits already are the trials).
pub fn contenders(order: &[CandidateResult], look_alike_decided: bool, refitted: bool) -> usize {
    let Some(first) = order.first() else { return 0 };
    if !refitted {
        return 1;
    }
    let partners = |r: &CandidateResult| match (EffectId::from_name(&first.name), EffectId::from_name(&r.name)) {
        (Some(a), Some(b)) => are_look_alikes(a, b),
        _ => false,
    };
    1 + order[1..]
        .iter()
        .take(MAX_CONTENDERS - 1)
        .take_while(|r| r.gain >= CONTENDER_SHARE * first.gain && !(look_alike_decided && partners(r)))
        .count()
}

/// The identification's state between rounds, and a trial's: the
/// profile so far, the effects named in it (each with the value it was
/// named at), and the calibrated rig constants.
#[derive(Debug, Clone)]
pub struct State {
    pub profile: Profile,
    pub named: Vec<(Candidate, f64)>,
    pub calibrated: BTreeMap<String, f64>,
}

impl State {
    /// The state before the first round: `nominal`, nothing named, each
    /// calibration at the profile's value.
    pub fn start(nominal: &Profile, opts: &Options) -> State {
        let calibrated = opts.calibrate.iter().map(|c| (c.path.clone(), nominal.get(&c.path).unwrap_or(f64::NAN))).collect();
        State { profile: nominal.clone(), named: Vec::new(), calibrated }
    }
}

/// `c` at `v` added to a state, the named effects (and calibrations)
/// refitted with it, and the resulting gap.
pub struct Trial {
    pub state: State,
    pub c: Candidate,
    pub gap: f64,
    pub evaluations: usize,
}

/// The [`Trial`] of `c` at `v`, or `None` if the value breaks a profile rule.
pub fn try_named(exp: &dyn Experiment, s: &State, opts: &Options, c: &Candidate, v: f64) -> Option<Trial> {
    let mut profile = c.apply(&s.profile, v)?;
    let mut named = s.named.to_vec();
    note_named(&mut named, c, v);
    let mut calibrated = s.calibrated.clone();
    let evaluations = if named.len() >= 2 || !opts.calibrate.is_empty() {
        refit(exp, &mut profile, &named, &opts.calibrate, &mut calibrated)
    } else {
        0
    };
    let gap = gap(exp, &profile).total();
    Some(Trial { state: State { profile, named, calibrated }, c: c.clone(), gap, evaluations })
}

/// Records a named candidate; a refit of an effect named earlier in this
/// run replaces that entry (keeping the first value it was refitted from).
fn note_named(named: &mut Vec<(Candidate, f64)>, c: &Candidate, v: f64) {
    if let Some(k) = named.iter().position(|(n, _)| n.id == c.id) {
        let from = named[k].0.refit_from;
        named[k] = (Candidate { refit_from: from, ..c.clone() }, v);
    } else {
        named.push((c.clone(), v));
    }
}

/// The round's note on its contenders: gains alike, decided by the gap
/// after the joint refit (`chosen`, the one named).
pub fn contest_note(tried: &[(CandidateResult, Trial)], chosen: &str) -> String {
    let each: Vec<String> =
        tried.iter().map(|(r, t)| format!("{} (held-out gain {:.1} %) leaves {:.4}", r.name, 100.0 * r.gain, t.gap)).collect();
    format!("contenders with gains alike, each added with the named effects refitted: {}; {chosen} named", each.join(", "))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(name: &str, gain: f64) -> CandidateResult {
        CandidateResult {
            name: name.into(),
            param: String::new(),
            value: 0.0,
            gain,
            in_sample_gain: gain,
            held_out: true,
            bic_delta: 1.0,
            significant: true,
            evaluations: 0,
            refit_from: None,
            at_bound: None,
        }
    }

    #[test]
    fn contenders_are_the_leading_gains_alike_and_not_a_decided_partner() {
        // The refsim seed-2 round: delay 6.5 %, viscous 6.3 %, pivot_coulomb 9.8 % at its bound (sorted last).
        let order = [result("delay", 0.065), result("viscous", 0.063), result("pivot_coulomb", 0.098), result("stribeck", 0.06)];
        assert_eq!(contenders(&order, false, true), MAX_CONTENDERS);
        assert_eq!(contenders(&order[..2], false, true), 2);
        // Nothing named and no calibration: the single fits are the trials.
        assert_eq!(contenders(&order, false, false), 1);
        // A gain under the share ends the contenders.
        let apart = [result("viscous", 0.10), result("delay", 0.079), result("stribeck", 0.095)];
        assert_eq!(contenders(&apart, false, true), 1);
        // The look-alike partner of the front is out once the pair was decided.
        let pair = [result("coulomb", 0.83), result("dead_zone", 0.83)];
        assert_eq!(contenders(&pair, true, true), 1);
        assert_eq!(contenders(&pair, false, true), 2);
        assert_eq!(contenders(&[], false, true), 0);
    }
}
