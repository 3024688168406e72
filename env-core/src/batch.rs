//! N rigs stepped together: a structure-of-arrays batch, parallel with rayon.
//!
//! The rigid-body state lives in one array per component (`x_m`, `x_dot_m_s`,
//! `theta_rad`, `theta_dot_rad_s`), the rest of each environment in its
//! [`EnvSlot`]. Each environment draws only from its own random stream, so a
//! batch is bit-for-bit the same whatever the thread count or chunking.

use rayon::prelude::*;

use crate::dynamics::State;
use crate::lanes::{self, LANES};
use crate::error::{ConfigError, Error, StepError};
use crate::model::Model;
use crate::profile::Profile;
use crate::scenario::{Scenario, MAX_KICK_RAD_S};
use crate::sensors::Observation;
use crate::sim::{reset_env, reset_env_with_model, step_env, EnvSlot};

/// One chunk of the batch as rayon's zip hands it over: the four state
/// arrays, the observations, then the slots with their commands.
type Lanes<'a> = (
    ((((&'a mut [f64], &'a mut [f64]), &'a mut [f64]), &'a mut [f64]), &'a mut [Observation]),
    (&'a mut [EnvSlot], &'a [f64]),
);

/// Fewest environments per rayon task: enough to amortize scheduling (on
/// this 2-core VM, 64 envs split into 2 tasks of 32 ran no faster than one).
const MIN_CHUNK: usize = 64;
/// Most environments per rayon task: small enough for work stealing to even out the threads.
const MAX_CHUNK: usize = 256;

/// Environments per rayon task for a batch of `n`: an even share per thread
/// within [`MIN_CHUNK`], [`MAX_CHUNK`] (4096 envs on 2 threads: 16 tasks of
/// 256, where 64-env tasks cost scheduling). The split never changes
/// results: each env draws only from its own stream.
fn chunk_size(n: usize) -> usize {
    if n <= MIN_CHUNK {
        // one chunk whatever the thread count: no look-up of the pool per step
        return MIN_CHUNK;
    }
    n.div_ceil(rayon::current_num_threads().max(1)).clamp(MIN_CHUNK, MAX_CHUNK)
}

pub struct Batch {
    profile: Profile,
    /// The profile compiled once: every reset's model when nothing is randomized.
    nominal: Model,
    scenario: Scenario,
    pub x_m: Vec<f64>,
    pub x_dot_m_s: Vec<f64>,
    pub theta_rad: Vec<f64>,
    pub theta_dot_rad_s: Vec<f64>,
    obs: Vec<Observation>,
    slots: Vec<EnvSlot>,
    /// Whether steps group envs on the four-lane path ([`crate::lanes`]);
    /// off, every env takes the scalar path (the reference the lanes are
    /// tested against, and the benchmark's peer).
    lanes: bool,
}

/// The most environments one batch holds (each keeps its model and buffers).
pub const MAX_ENVS: usize = 1_000_000;

impl Batch {
    /// `n` environments, environment `i` seeded with `seed + i`, already reset.
    pub fn new(profile: Profile, scenario: Scenario, n: usize, seed: u64) -> Result<Batch, ConfigError> {
        if n == 0 {
            return Err(ConfigError::new("num_envs", "must be at least 1, got 0"));
        }
        if n > MAX_ENVS {
            // refused here rather than aborting the process on a failed allocation
            return Err(ConfigError::new("num_envs", format!("must be at most {MAX_ENVS}, got {n}")));
        }
        scenario.validate()?;
        let model = Model::from_profile(&profile)?;
        let mut b = Batch {
            profile,
            nominal: model,
            scenario,
            x_m: vec![0.0; n],
            x_dot_m_s: vec![0.0; n],
            theta_rad: vec![0.0; n],
            theta_dot_rad_s: vec![0.0; n],
            obs: vec![[0.0; 4]; n],
            slots: (0..n).map(|i| EnvSlot::new(model, seed.wrapping_add(i as u64))).collect(),
            lanes: true,
        };
        b.reset_all(Some(seed))?;
        Ok(b)
    }

    pub fn len(&self) -> usize {
        self.slots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Resets every environment, environment `i` seeded with `seed + i`.
    pub fn reset_all(&mut self, seed: Option<u64>) -> Result<(), ConfigError> {
        (0..self.len()).try_for_each(|i| self.reset_valid(i, seed.map(|s| s.wrapping_add(i as u64))))
    }

    /// Resets environment `i`; with `seed`, its stream restarts from it.
    pub fn reset_env(&mut self, i: usize, seed: Option<u64>) -> Result<(), Error> {
        let n = self.len();
        if i >= n {
            return Err(StepError::BadIndex { index: i, len: n }.into());
        }
        Ok(self.reset_valid(i, seed)?)
    }

    /// [`Batch::reset_env`] on an index known to be in range: only a
    /// randomized draw the profile rejects can fail.
    fn reset_valid(&mut self, i: usize, seed: Option<u64>) -> Result<(), ConfigError> {
        let mut s = self.state(i);
        let obs = if !self.profile.is_randomized() {
            reset_env_with_model(&mut self.slots[i], &mut s, self.nominal, &self.scenario, seed)
        } else {
            reset_env(&mut self.slots[i], &mut s, &self.profile, &self.scenario, seed)?
        };
        self.set_state_unchecked(i, s);
        self.obs[i] = obs;
        Ok(())
    }

    /// Switches the four-lane path on (the default) or off. Results are
    /// the same bits either way; off is the scalar reference path.
    pub fn set_lanes(&mut self, on: bool) {
        self.lanes = on;
    }

    /// The model compiled from the batch's profile without its random draws.
    pub fn nominal(&self) -> &Model {
        &self.nominal
    }

    /// Advances every environment by one control period. `commands` holds one
    /// command per environment in the actuation's unit (A, V or N).
    pub fn step(&mut self, commands: &[f64]) -> Result<(), StepError> {
        self.step_masked(commands, None)
    }

    /// Like [`Batch::step`], but advances only the environments whose `active`
    /// flag is set; the others (and their random streams) are left untouched.
    /// Vector front ends use it to reset finished environments instead of
    /// stepping them, so that environment `i` stays identical to a lone
    /// environment with the same seed. Commands of inactive environments are
    /// not looked at.
    pub fn step_where(&mut self, commands: &[f64], active: &[bool]) -> Result<(), StepError> {
        if active.len() != self.len() {
            return Err(StepError::WrongLength { expected: self.len(), got: active.len() });
        }
        self.step_masked(commands, Some(active))
    }

    fn step_masked(&mut self, commands: &[f64], active: Option<&[bool]>) -> Result<(), StepError> {
        let n = self.len();
        if commands.len() != n {
            return Err(StepError::WrongLength { expected: n, got: commands.len() });
        }
        let is_active = |i: usize| active.is_none_or(|a| a[i]);
        if let Some((index, &value)) = commands.iter().enumerate().find(|(i, u)| is_active(*i) && !u.is_finite()) {
            return Err(StepError::NonFinite { index, value });
        }
        let scenario = &self.scenario;
        let size = chunk_size(n);
        let grouped = self.lanes;
        let work = |(chunk, lanes): (usize, Lanes<'_>)| step_chunk(lanes, |j| is_active(chunk * size + j), scenario, grouped);
        if n <= size {
            let lanes = (&mut self.x_m[..], &mut self.x_dot_m_s[..]);
            let lanes = (((lanes, &mut self.theta_rad[..]), &mut self.theta_dot_rad_s[..]), &mut self.obs[..]);
            work((0, (lanes, (&mut self.slots[..], commands))));
        } else {
            self.x_m
                .par_chunks_mut(size)
                .zip(self.x_dot_m_s.par_chunks_mut(size))
                .zip(self.theta_rad.par_chunks_mut(size))
                .zip(self.theta_dot_rad_s.par_chunks_mut(size))
                .zip(self.obs.par_chunks_mut(size))
                .zip(self.slots.par_chunks_mut(size).zip(commands.par_chunks(size)))
                .enumerate()
                .for_each(work);
        }
        Ok(())
    }

    /// The measured observation of environment `i` (after the last step or reset).
    pub fn observation(&self, i: usize) -> Observation {
        self.obs[i]
    }

    /// All measured observations, environment-major.
    pub fn observations(&self) -> &[Observation] {
        &self.obs
    }

    /// The true state of environment `i`.
    pub fn state(&self, i: usize) -> State {
        State { x_m: self.x_m[i], x_dot_m_s: self.x_dot_m_s[i], theta_rad: self.theta_rad[i], theta_dot_rad_s: self.theta_dot_rad_s[i] }
    }

    /// Overwrites the true state of environment `i` (tests, replay from data).
    pub fn set_state(&mut self, i: usize, s: State) -> Result<(), StepError> {
        if i >= self.len() {
            return Err(StepError::BadIndex { index: i, len: self.len() });
        }
        const FIELDS: [&str; 4] = ["state.x_m", "state.x_dot_m_s", "state.theta_rad", "state.theta_dot_rad_s"];
        for (field, v) in FIELDS.iter().zip(s.to_array()) {
            if !v.is_finite() {
                return Err(StepError::NonFiniteValue { field, value: v });
            }
        }
        self.set_state_unchecked(i, s);
        Ok(())
    }

    fn set_state_unchecked(&mut self, i: usize, s: State) {
        self.x_m[i] = s.x_m;
        self.x_dot_m_s[i] = s.x_dot_m_s;
        self.theta_rad[i] = s.theta_rad;
        self.theta_dot_rad_s[i] = s.theta_dot_rad_s;
    }

    /// Per-environment record (model, time, applied command).
    pub fn slot(&self, i: usize) -> &EnvSlot {
        &self.slots[i]
    }

    /// Adds an impulsive change of angular velocity to environment `i` now
    /// (at most [`MAX_KICK_RAD_S`](crate::scenario::MAX_KICK_RAD_S) either way).
    pub fn kick(&mut self, i: usize, delta_theta_dot_rad_s: f64) -> Result<(), StepError> {
        if i >= self.len() {
            return Err(StepError::BadIndex { index: i, len: self.len() });
        }
        if !delta_theta_dot_rad_s.is_finite() {
            return Err(StepError::NonFiniteValue { field: "delta_theta_dot_rad_s", value: delta_theta_dot_rad_s });
        }
        if delta_theta_dot_rad_s.abs() > MAX_KICK_RAD_S {
            let (field, value, limit, unit) = ("delta_theta_dot_rad_s", delta_theta_dot_rad_s, MAX_KICK_RAD_S, "rad/s");
            return Err(StepError::OutOfRange { field, value, limit, unit });
        }
        self.theta_dot_rad_s[i] += delta_theta_dot_rad_s;
        Ok(())
    }
}

/// Steps the active envs of one chunk: those whose model the four-lane
/// path covers in groups of four ([`crate::lanes`]), the rest (and a last
/// group short of four, and every env unless `grouped`) one by one. Each env draws only from its own
/// stream and starts its period from its own remembered sine and cosine
/// (`EnvSlot::trig_memory`), so the grouping never changes a result.
fn step_chunk(lanes: Lanes<'_>, is_active: impl Fn(usize) -> bool, scenario: &Scenario, grouped: bool) {
    let (((((x, xd), th), thd), obs), (slots, u)) = lanes;
    let mut group = [0usize; LANES];
    let mut filled = 0;
    for j in 0..slots.len() {
        if !is_active(j) {
            continue;
        }
        if !grouped || !lanes::covers(&slots[j].model) {
            step_one(j, (x, xd, th, thd), obs, slots, u, scenario);
            continue;
        }
        group[filled] = j;
        filled += 1;
        if filled == LANES {
            step_group(group, (x, xd, th, thd), obs, slots, u, scenario);
            filled = 0;
        }
    }
    for &j in &group[..filled] {
        step_one(j, (x, xd, th, thd), obs, slots, u, scenario);
    }
}

/// A chunk's four state arrays.
type StateLanes<'a, 'b> = (&'b mut [f64], &'b mut [f64], &'b mut [f64], &'b mut [f64]);

fn load(s: &StateLanes<'_, '_>, j: usize) -> State {
    State { x_m: s.0[j], x_dot_m_s: s.1[j], theta_rad: s.2[j], theta_dot_rad_s: s.3[j] }
}

fn store(s: &mut StateLanes<'_, '_>, j: usize, v: State) {
    (s.0[j], s.1[j], s.2[j], s.3[j]) = (v.x_m, v.x_dot_m_s, v.theta_rad, v.theta_dot_rad_s);
}

/// Env `j` of a chunk through [`step_env`].
#[inline(always)]
fn step_one(j: usize, mut states: StateLanes<'_, '_>, obs: &mut [Observation], slots: &mut [EnvSlot], u: &[f64], scenario: &Scenario) {
    let mut s = load(&states, j);
    obs[j] = step_env(&mut slots[j], &mut s, u[j], scenario);
    store(&mut states, j, s);
}

/// Envs `group` of a chunk (distinct, in range) through [`lanes::step_four`].
/// Out of line, so that inlining [`step_one`] leaves the chunk's loop as lean as before.
#[inline(never)]
fn step_group(
    group: [usize; LANES],
    mut states: StateLanes<'_, '_>,
    obs: &mut [Observation],
    slots: &mut [EnvSlot],
    u: &[f64],
    scenario: &Scenario,
) {
    let Ok(four) = slots.get_disjoint_mut(group) else {
        // unreachable: the chunk's loop hands over distinct indices in range
        for j in group {
            step_one(j, (&mut *states.0, &mut *states.1, &mut *states.2, &mut *states.3), obs, slots, u, scenario);
        }
        return;
    };
    let mut s = group.map(|j| load(&states, j));
    let refs: [&mut State; LANES] = s.each_mut();
    let readings = lanes::step_four(four, refs, group.map(|j| u[j]), scenario);
    for (l, &j) in group.iter().enumerate() {
        obs[j] = readings[l];
        store(&mut states, j, s[l]);
    }
}
