//! Domain randomization: per-episode draws of profile parameters.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::error::ConfigError;
use crate::model::Model;
use crate::profile::Profile;

/// The rig of one draw: every randomized parameter drawn (in key order, so a
/// seed always gives the same draw; whole counts rounded), then every scale
/// group's factor (in name order, after the ranges, so profiles without
/// groups draw as before) times the base values. The result has no
/// randomization left: it is one fixed rig.
pub fn draw_profile(base: &Profile, rng: &mut Xoshiro256PlusPlus) -> Result<Profile, ConfigError> {
    let mut p = base.clone();
    p.randomize.clear();
    p.randomize_scales.clear();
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
    Ok(p)
}

/// The model of one episode: [`draw_profile`] compiled (the profile itself
/// when nothing is randomized: no draw, no copy).
pub fn sample_model(base: &Profile, rng: &mut Xoshiro256PlusPlus) -> Result<Model, ConfigError> {
    if !base.is_randomized() {
        return Model::from_profile(base);
    }
    Model::from_profile(&draw_profile(base, rng)?)
}

impl Profile {
    /// The rig an env seeded `seed` simulates in its first episode: the
    /// randomized parameters drawn from the stream an env's reset starts with
    /// (held-out rigs for a benchmark, drawn the way training draws them).
    pub fn draw(&self, seed: u64) -> Result<Profile, ConfigError> {
        draw_profile(self, &mut Xoshiro256PlusPlus::seed_from_u64(seed))
    }
}
