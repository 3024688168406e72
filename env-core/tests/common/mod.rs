//! Helpers shared by the env-core integration tests (one copy, so every
//! test drives the rig with the same controller).

/// The report's rig controller (Table 7, current drive, dead-zone
/// compensated, Appendix Ie map), u = map(-K y) in A.
pub fn report_lqr(y: &[f64; 4]) -> f64 {
    const K: [f64; 4] = [-7.2231, -15.9656, -77.7324, -17.5079];
    let f: f64 = -(0..4).map(|i| K[i] * y[i]).sum::<f64>();
    let u = if f > 1.0 {
        0.482 * f + 2.51
    } else if f < -1.0 {
        0.482 * f - 2.51
    } else {
        0.0
    };
    u.clamp(-12.0, 12.0)
}

use env_core::observation::{Layout, ObsKind, Observer};
use env_core::{ActionSpec, ActionUnits, Autoreset, Profile, Scenario, State, StepOut, TaskBatch, TaskKind, TaskSpec};

/// N rigs with an observer of `kind` in `layout` each, stepped by commands
/// in A as sent (physical actions, unclipped: the amplifier saturates them
/// itself): the task layer's observers, over the physics batch.
#[allow(dead_code)]
pub struct Observed {
    pub tb: TaskBatch,
    rows: Vec<f32>,
    reward: Vec<f64>,
    flags: (Vec<bool>, Vec<bool>),
    cause: Vec<u8>,
}

#[allow(dead_code)]
impl Observed {
    pub fn new(p: Profile, sc: Scenario, n: usize, seed: u64, kind: ObsKind, layout: Layout) -> Observed {
        let mut spec = TaskSpec::default_on(TaskKind::Balance, &p).unwrap();
        spec.action = ActionSpec::new(ActionUnits::Physical, 12.0, false).unwrap();
        spec.observation.kind = kind;
        spec.observation.layout = layout;
        spec.scenario = sc;
        let tb = TaskBatch::new(p, spec, n, seed, Autoreset::Off).unwrap();
        let w = tb.width();
        Observed { tb, rows: vec![0.0; n * w], reward: vec![0.0; n], flags: (vec![false; n], vec![false; n]), cause: vec![0; n] }
    }

    pub fn set_lanes(&mut self, on: bool) {
        self.tb.set_lanes(on);
    }

    pub fn step(&mut self, commands: &[f64]) {
        let out = StepOut {
            obs: &mut self.rows,
            reward: &mut self.reward,
            terminated: &mut self.flags.0,
            truncated: &mut self.flags.1,
            cause: &mut self.cause,
            final_obs: None,
        };
        self.tb.step(commands, out).unwrap();
    }

    /// The measured reading of env `i`.
    pub fn reading(&self, i: usize) -> [f64; 4] {
        self.tb.batch().observation(i)
    }

    pub fn state(&self, i: usize) -> State {
        self.tb.batch().state(i)
    }

    pub fn observer(&self, i: usize) -> &Observer {
        self.tb.observer(i).unwrap()
    }
}
