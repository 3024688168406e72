//! What sysid takes from the effect catalog: the search ranges and the
//! look-alike pairs are the catalog's, so a new effect is searched and
//! paired by its catalog entry alone.

use env_core::{EffectId, Profile, CATALOG};
use sysid::candidate;
use sysid::LOOK_ALIKES;

#[test]
fn look_alike_pairs_are_the_catalogs_and_symmetric() {
    let mut from_catalog = Vec::new();
    for (i, e) in CATALOG.iter().enumerate() {
        let id = EffectId::ALL[i];
        for &other in e.lookalikes {
            assert!(other.spec().lookalikes.contains(&id), "{} lists {} but not back", e.name, other.name());
            if id < other {
                from_catalog.push((id, other));
            }
        }
    }
    let mut in_sysid: Vec<(EffectId, EffectId)> = LOOK_ALIKES.iter().map(|(a, b, _)| (*a.min(b), *a.max(b))).collect();
    from_catalog.sort();
    in_sysid.sort();
    assert_eq!(from_catalog, in_sysid, "every catalog pair has its separating experiment in sysid, and no other");
}

#[test]
fn every_searchable_effect_is_a_candidate_with_the_catalogs_range() {
    let p = Profile::ideal(env_core::Actuation::Current);
    for (i, e) in CATALOG.iter().enumerate() {
        let id = EffectId::ALL[i];
        let c = candidate(id, &p, 12.0);
        match (e.search, c) {
            (None, None) => {}
            (Some(s), Some(c)) => {
                assert_eq!(c.scale, s.scale, "{}", e.name);
                if id != EffectId::Saturation {
                    let spec = &e.params[0];
                    assert_eq!((c.low, c.high), (s.low.max(spec.min), s.high.min(spec.max)), "{}", e.name);
                }
            }
            (s, c) => panic!("{}: catalog search {s:?}, candidate {c:?}", e.name),
        }
    }
}
