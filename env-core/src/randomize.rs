//! Domain randomization: per-episode draws of profile parameters.

use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::error::ConfigError;
use crate::model::Model;
use crate::profile::Profile;

/// Draws every randomized parameter (in key order, so a seed always gives the
/// same draw) and compiles the resulting model.
pub fn sample_model(base: &Profile, rng: &mut Xoshiro256PlusPlus) -> Result<Model, ConfigError> {
    if base.randomize.is_empty() {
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
    Model::from_profile(&p)
}
