//! Domain randomization: per-episode draws of profile parameters.

use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::error::ConfigError;
use crate::model::Model;
use crate::profile::Profile;

/// Draws every randomized parameter (in key order, so a seed always gives the
/// same draw), then every scale group's factor (in name order, after the
/// ranges, so profiles without groups draw as before), and compiles the
/// resulting model.
pub fn sample_model(base: &Profile, rng: &mut Xoshiro256PlusPlus) -> Result<Model, ConfigError> {
    if !base.is_randomized() {
        return Model::from_profile(base);
    }
    let mut p = base.clone();
    for (path, r) in &base.randomize {
        let mut v = if r.high > r.low { rng.random_range(r.low..r.high) } else { r.low };
        if p.spec_of(path)?.integer {
            v = v.round();
        }
        p.set(path, v)?;
    }
    for g in base.randomize_scales.values() {
        let f = if g.high > g.low { rng.random_range(g.low..g.high) } else { g.low };
        for path in &g.paths {
            let v = base.get(path)?;
            p.set(path, v * f)?;
        }
    }
    Model::from_profile(&p)
}
