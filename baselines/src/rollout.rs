//! Closed-loop runs inside the Rust batch.

use env_core::{Batch, ConfigError, Profile, Scenario};

use crate::controllers::Controller;

/// One recorded closed-loop run.
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    pub t_s: Vec<f64>,
    /// True states.
    pub state: Vec<[f64; 4]>,
    /// Measured observations the controller saw.
    pub obs: Vec<[f64; 4]>,
    /// Commands the controller sent (A, V or N).
    pub command: Vec<f64>,
}

/// Runs `controller` on one rig for `seconds`, recording every period.
pub fn run(
    profile: &Profile,
    scenario: &Scenario,
    controller: &mut dyn Controller,
    seconds: f64,
    seed: u64,
) -> Result<Trajectory, ConfigError> {
    let mut batch = Batch::new(profile.clone(), scenario.clone(), 1, seed)?;
    controller.reset();
    let period = batch.slot(0).model.period_s;
    let steps = (seconds / period).round() as usize;
    let mut tr = Trajectory::default();
    for k in 0..steps {
        let obs = batch.observation(0);
        let u = controller.command(&obs);
        tr.t_s.push(k as f64 * period);
        tr.state.push(batch.state(0).to_array());
        tr.obs.push(obs);
        tr.command.push(u);
        batch.step(&[u]).map_err(|e| ConfigError::new("command", e.to_string()))?;
    }
    Ok(tr)
}
