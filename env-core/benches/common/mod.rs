//! The Balance task as the speed figures run it, shared by the criterion
//! bench (`benches/batch_step.rs`) and the step-rate probe
//! (`examples/steprate.rs`), so the two measure the same env: the env's
//! default contract on the default profile (`TaskSpec::default_on`: the
//! measured observation, the rig's 12 A range, 0.5 rad and 0.5 m limits,
//! 2000 steps).

use env_core::{Profile, TaskKind, TaskSpec};

pub fn balance_spec() -> TaskSpec {
    TaskSpec::default_on(TaskKind::Balance, &Profile::report_rig()).expect("the default profile's Balance contract")
}
