//! N envs of one task: the physics [`Batch`] read through a [`TaskSpec`].
//!
//! One [`TaskBatch::step`] takes the actions as the learner sends them
//! (action units), turns them into commands by the spec, advances the rigs,
//! and writes observation rows, rewards, terminated / truncated flags and the
//! cause of each episode's end. It also runs gymnasium's autoreset modes, so
//! a vector step is one call with no per-environment work outside Rust. The
//! Python bindings only move these buffers to numpy.
//!
//! What a policy sees is this layer's: each env's [`Observer`] lives here,
//! fed after the physics step with the reading the engine wrote for it (the
//! true state for [`ObsKind::State`]) and the command sent. The physics
//! batch knows nothing of observers.

use rayon::prelude::*;

use crate::batch::Batch;
use crate::dynamics::{set_sin_cos_memory, State};
use crate::error::{ConfigError, Error, StepError};
use crate::observation::{ObsKind, Observer};
use crate::profile::Profile;
use crate::task::{Cause, TaskSpec};

/// Batches above this many envs are scored and observed in parallel.
const PARALLEL_ABOVE: usize = 64;
/// Fewest envs per rayon task in the scoring and observation passes.
const MIN_PER_TASK: usize = 256;

/// What happens to an env whose episode ended (gymnasium's `AutoresetMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Autoreset {
    /// Nothing: the caller resets (single envs, the rig).
    Off,
    /// The next step resets it instead of stepping it (its action is
    /// ignored) and reports reward 0 with both flags false.
    NextStep,
    /// Reset within the same step; the finished row goes to `final_obs`.
    SameStep,
}

/// Output buffers of one step, environment-major; `obs` and `final_obs` hold
/// `num_envs x width` entries.
pub struct StepOut<'a> {
    pub obs: &'a mut [f32],
    pub reward: &'a mut [f64],
    pub terminated: &'a mut [bool],
    pub truncated: &'a mut [bool],
    /// [`Cause::code`]: 0 running, 1 angle, 2 soft limit, 3 time limit.
    pub cause: &'a mut [u8],
    /// Same-step autoreset: the last row of each env that finished (other rows untouched).
    pub final_obs: Option<&'a mut [f32]>,
}

pub struct TaskBatch {
    batch: Batch,
    spec: TaskSpec,
    /// Each env's observer: what its policy sees.
    ///
    /// Why a pass of its own after the physics, and not each env's update
    /// beside its step inside the physics' chunks (the layout before): the
    /// engine then knows nothing of observers, and the pass costs about 1 %.
    /// Under callgrind (one thread, Balance, measured rows, random actions,
    /// `examples/steprate.rs`), a step takes 4710 instructions at N = 1
    /// against 4656 beside the physics (+1.2 %), 2032 against 2011 an env at
    /// N = 4096 (+1.1 %; +0.9 L1 write misses, -2.7 L1 instruction misses an
    /// env, last-level misses unchanged); with the estimate 11938 against
    /// 11883 at N = 1 (+0.5 %), 9261 against 9238 at N = 4096 (+0.3 %).
    /// Wall-clock differences were below the shared machine's noise.
    observers: Vec<Observer>,
    autoreset: Autoreset,
    /// Commands in A / V / N (scratch).
    commands: Vec<f64>,
    /// Next-step autoreset: the envs this step resets instead of stepping.
    pending: Vec<bool>,
    /// The envs this step advances: `!pending` (scratch, so a step allocates nothing).
    active: Vec<bool>,
    /// Entries of the observer's part of a row; the task's follow.
    observer_width: usize,
}

impl TaskBatch {
    /// `n` envs of `spec` on `profile`, env `i` seeded with `seed + i`, reset.
    pub fn new(profile: Profile, spec: TaskSpec, n: usize, seed: u64, autoreset: Autoreset) -> Result<TaskBatch, ConfigError> {
        spec.validate()?;
        let batch = Batch::new(profile, spec.scenario.clone(), n, seed)?;
        let proto = spec.observation.observer(batch.nominal())?;
        let observer_width = proto.width();
        let mut tb = TaskBatch {
            batch,
            spec,
            observers: vec![proto; n],
            autoreset,
            commands: vec![0.0; n],
            pending: vec![false; n],
            active: vec![true; n],
            observer_width,
        };
        (0..n).for_each(|i| tb.restart_observer(i));
        Ok(tb)
    }

    /// Env `i`'s observer primed with what it reads now (after a reset, or
    /// a true state overwritten or kicked between steps).
    fn restart_observer(&mut self, i: usize) {
        let first = observed(&self.batch, i, self.observers[i].kind());
        self.observers[i].reset(&first);
    }

    /// Feeds every stepped env's observer its new reading and the command
    /// sent. An env's observer runs on the trigonometry its period ended on
    /// (`EnvSlot::trig_memory` set on the thread first), as the same env
    /// alone would: the estimate's model step reads it. (Set for every
    /// option: a branch on the option to skip it took more instructions a
    /// step at N = 4096 under callgrind, 2064 against 2032.)
    fn observe(&mut self, stepped: Option<&[bool]>) {
        let (b, commands) = (&self.batch, &self.commands);
        let one = |i: usize, o: &mut Observer| {
            if stepped.is_none_or(|a| a[i]) {
                set_sin_cos_memory(b.slot(i).trig_memory);
                o.update(&observed(b, i, o.kind()), commands[i]);
            }
        };
        if self.len() <= PARALLEL_ABOVE {
            self.observers.iter_mut().enumerate().for_each(|(i, o)| one(i, o));
        } else {
            self.observers.par_iter_mut().enumerate().with_min_len(MIN_PER_TASK).for_each(|(i, o)| one(i, o));
        }
    }

    pub fn len(&self) -> usize {
        self.batch.len()
    }

    pub fn is_empty(&self) -> bool {
        self.batch.is_empty()
    }

    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    /// The physics underneath (states, slots, readings).
    pub fn batch(&self) -> &Batch {
        &self.batch
    }

    /// The four-lane path on or off ([`Batch::set_lanes`]): the same bits either way.
    pub fn set_lanes(&mut self, on: bool) {
        self.batch.set_lanes(on);
    }

    /// Entries of one observation row: the observer's, then the task's.
    pub fn width(&self) -> usize {
        self.observer_width + self.spec.extra_width()
    }

    /// +- bound of each entry of a row.
    pub fn bounds(&self) -> Vec<f64> {
        let mut b = self.observers[0].bounds();
        b.extend(self.spec.extra_bounds());
        b
    }

    /// Time of env `i`, s.
    pub fn time_s(&self, i: usize) -> f64 {
        self.spec.time_s(self.batch.slot(i).steps)
    }

    /// Steps every env by the spec (see the module doc). Nothing changes and
    /// no buffer is written when an action is bad or an env diverges.
    pub fn step(&mut self, actions: &[f64], mut out: StepOut<'_>) -> Result<(), Error> {
        self.check_out(actions.len(), &out)?;
        let any_pending = self.pending.iter().any(|&p| p);
        for (i, &a) in actions.iter().enumerate() {
            self.commands[i] = if self.pending[i] { 0.0 } else { self.spec.action.command(i, a)? };
        }
        let diverged = if any_pending {
            self.active.iter_mut().zip(&self.pending).for_each(|(a, p)| *a = !p);
            self.batch.step_where(&self.commands, &self.active)?;
            self.first_diverged(Some(&self.active))
        } else {
            self.batch.step(&self.commands)?;
            self.first_diverged(None)
        };
        if let Some(e) = diverged {
            return Err(e.into());
        }
        let active = std::mem::take(&mut self.active);
        self.observe(any_pending.then_some(&active[..]));
        self.active = active;
        self.score(out.reward, out.terminated, out.truncated, out.cause);
        for i in 0..self.len() {
            if self.pending[i] {
                self.reset_in_range(i)?;
            }
        }
        self.write_obs(out.obs);
        let done = |i: usize| out.terminated[i] || out.truncated[i];
        match self.autoreset {
            Autoreset::Off => {}
            Autoreset::NextStep => (0..self.len()).for_each(|i| self.pending[i] = done(i)),
            Autoreset::SameStep => {
                let w = self.width();
                for i in (0..self.len()).filter(|&i| done(i)) {
                    if let Some(f) = out.final_obs.as_deref_mut() {
                        f[i * w..(i + 1) * w].copy_from_slice(&out.obs[i * w..(i + 1) * w]);
                    }
                    self.reset_in_range(i)?;
                    self.write_row(i, &mut out.obs[i * w..(i + 1) * w]);
                }
            }
        }
        Ok(())
    }

    /// Rewards and end flags of the step just taken; an env reset by the
    /// next-step autoreset scores 0 with both flags false. Parallel over
    /// large batches, like the physics (each env's score is its own).
    fn score(&self, reward: &mut [f64], terminated: &mut [bool], truncated: &mut [bool], cause: &mut [u8]) {
        let b = &self.batch;
        let one = |i: usize, r: &mut f64, te: &mut bool, tr: &mut bool, c: &mut u8| {
            if self.pending[i] {
                (*r, *te, *tr, *c) = (0.0, false, false, 0);
                return;
            }
            let slot = b.slot(i);
            *r = self.spec.reward(b.x_m[i], b.theta_rad[i], b.theta_dot_rad_s[i], slot.applied, self.spec.time_s(slot.steps));
            let (term, trunc, why) = self.spec.termination.outcome(b.x_m[i], b.theta_rad[i], slot.steps);
            (*te, *tr, *c) = (term, trunc, Cause::code(why));
        };
        let lanes = reward.iter_mut().zip(terminated.iter_mut()).zip(truncated.iter_mut()).zip(cause.iter_mut());
        if self.len() <= PARALLEL_ABOVE {
            lanes.enumerate().for_each(|(i, (((r, te), tr), c))| one(i, r, te, tr, c));
        } else {
            reward
                .par_iter_mut()
                .zip(terminated.par_iter_mut())
                .zip(truncated.par_iter_mut())
                .zip(cause.par_iter_mut())
                .enumerate()
                .with_min_len(MIN_PER_TASK)
                .for_each(|(i, (((r, te), tr), c))| one(i, r, te, tr, c));
        }
    }

    fn first_diverged(&self, active: Option<&[bool]>) -> Option<StepError> {
        let b = &self.batch;
        (0..self.len()).filter(|&i| active.is_none_or(|a| a[i])).find_map(|i| {
            let s = b.state(i).to_array();
            (!s.iter().all(|v| v.is_finite())).then(|| StepError::Diverged { env: i, state: s, steps: b.slot(i).steps })
        })
    }

    fn check_out(&self, n_actions: usize, out: &StepOut<'_>) -> Result<(), StepError> {
        let n = self.len();
        if n_actions != n {
            return Err(StepError::WrongLength { expected: n, got: n_actions });
        }
        let w = self.width();
        let ok = out.obs.len() == n * w
            && out.reward.len() == n
            && out.terminated.len() == n
            && out.truncated.len() == n
            && out.cause.len() == n
            && out.final_obs.as_ref().is_none_or(|f| f.len() == n * w);
        if ok {
            Ok(())
        } else {
            Err(StepError::WrongLength { expected: n * w, got: out.obs.len() })
        }
    }

    /// Every env's observation row into `obs` (`num_envs x width`).
    pub fn write_obs(&self, obs: &mut [f32]) {
        let w = self.width();
        let rows = &mut obs[..self.len() * w];
        if self.len() <= PARALLEL_ABOVE {
            rows.chunks_exact_mut(w).enumerate().for_each(|(i, row)| self.write_row(i, row));
        } else {
            rows.par_chunks_exact_mut(w).enumerate().with_min_len(MIN_PER_TASK).for_each(|(i, row)| self.write_row(i, row));
        }
    }

    /// Env `i`'s row: the observer's entries, then the task's at the env's time.
    pub fn write_row(&self, i: usize, row: &mut [f32]) {
        let ow = self.observer_width;
        self.observers[i].write(&mut row[..ow]);
        self.spec.write_extra(self.time_s(i), &mut row[ow..]);
    }

    /// Resets every env; with `seed`, env `i` restarts its stream from `seed + i`.
    pub fn reset_all(&mut self, seed: Option<u64>) -> Result<(), ConfigError> {
        self.pending.fill(false);
        self.batch.reset_all(seed)?;
        (0..self.len()).for_each(|i| self.restart_observer(i));
        Ok(())
    }

    /// Resets env `i`; with `seed`, its stream restarts from it.
    pub fn reset_env(&mut self, i: usize, seed: Option<u64>) -> Result<(), Error> {
        self.batch.reset_env(i, seed)?;
        self.pending[i] = false;
        self.restart_observer(i);
        Ok(())
    }

    fn reset_in_range(&mut self, i: usize) -> Result<(), Error> {
        self.reset_env(i, None)
    }

    /// The observer of env `i` (what its policy sees).
    pub fn observer(&self, i: usize) -> Option<&Observer> {
        self.observers.get(i)
    }

    /// Overwrites the true state of env `i`; a true-state observer shows it at once.
    pub fn set_state(&mut self, i: usize, s: State) -> Result<(), StepError> {
        self.batch.set_state(i, s)?;
        self.refresh_state_observer(i);
        Ok(())
    }

    /// Adds a tap to env `i`'s angular velocity now; a true-state observer shows it at once.
    pub fn kick(&mut self, i: usize, delta_theta_dot_rad_s: f64) -> Result<(), StepError> {
        self.batch.kick(i, delta_theta_dot_rad_s)?;
        self.refresh_state_observer(i);
        Ok(())
    }

    fn refresh_state_observer(&mut self, i: usize) {
        if self.observers[i].kind() == ObsKind::State {
            self.restart_observer(i);
        }
    }
}

/// What env `i`'s observer reads: its reading, or the true state for a true-state observer.
fn observed(b: &Batch, i: usize, kind: ObsKind) -> [f64; 4] {
    if kind.reads_true_state() {
        b.state(i).to_array()
    } else {
        b.observation(i)
    }
}
