//! The Balance task as the speed figures run it, shared by the criterion
//! bench (`benches/batch_step.rs`) and the step-rate probe
//! (`examples/steprate.rs`), so the two measure the same env: the measured
//! observation, the rig's 12 A range, 0.5 rad and 0.5 m limits, 2000 steps.

use env_core::observation::ObsKind;
use env_core::{ActionSpec, ObservationSpec, Scenario, TaskKind, TaskSpec, Termination};

pub fn balance_spec() -> TaskSpec {
    let d = TaskKind::Balance.defaults();
    TaskSpec {
        kind: TaskKind::Balance,
        action: ActionSpec::new(-1.0, 1.0, 12.0, true).unwrap(),
        observation: ObservationSpec { kind: ObsKind::Measured, layout: d.layout, command_limit: 12.0, reading_bounds: None, observer_profile: None },
        termination: Termination { max_angle_rad: 0.5, x_limit_m: 0.5, max_steps: 2000 },
        scenario: Scenario { initial: d.initial, kicks: d.kicks },
        reference: None,
        reward_command_limit: 12.0,
        period_s: 0.005,
    }
}
