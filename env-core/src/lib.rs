//! # env-core: a simulator of the report's cart-pendulum rig
//!
//! Pure Rust, no Python. The modules follow the signal chain:
//!
//! - [`effects`]: the catalog of switchable non-ideal effects (the spine);
//! - [`params`], [`profile`]: rig profiles in TOML, with named, ranged fields;
//! - [`actuator`]: amplifier and motor, command to force;
//! - [`friction`]: rail friction with true stick-slip;
//! - [`dynamics`]: the nonlinear rigid body (report eqs. 9, 10);
//! - [`sensors`]: encoder, potentiometer, ADC, filtered derivative;
//! - [`model`]: a profile compiled into coefficients, and one substep;
//! - [`sim`], [`batch`]: one control period of one rig, and N rigs in parallel;
//! - [`lanes`]: four rigs' periods at once in vector arithmetic, bit for bit the scalar path;
//! - [`scenario`], [`randomize`]: initial states, kicks, domain randomization;
//! - [`linear`]: Jacobians, the report's linear models, ZOH discretization;
//! - [`observation`], [`estimator`]: what a policy sees (reading, true state,
//!   history, Kalman estimate), the same in simulation and on the rig;
//! - [`task`], [`options`], [`task_batch`]: the env's contract (actions,
//!   observation row, reward, termination, starts and kicks), the env's
//!   keywords that build it, checked once, and N envs stepped by it.

pub mod actuator;
pub mod batch;
pub mod dynamics;
pub mod effects;
pub mod error;
pub mod estimator;
pub mod friction;
pub mod lanes;
pub mod linear;
pub mod model;
pub mod observation;
pub mod options;
pub mod params;
pub mod profile;
pub mod randomize;
pub mod scenario;
pub mod sensors;
#[cfg(target_arch = "x86_64")]
mod simd4;
pub mod sim;
pub mod task;
pub mod task_batch;

pub use batch::Batch;
pub use dynamics::State;
pub use effects::{effect_names, EffectId, CATALOG};
pub use error::{ConfigError, Error, StepError};
pub use model::Model;
pub use observation::{Layout, ObsKind, Observer};
pub use profile::{Actuation, Profile, ScaleGroup};
pub use scenario::{InitialState, Kick, Scenario};
pub use options::EnvOptions;
pub use task::{ActionSpec, ActionUnits, Cause, ObservationSpec, Reference, TaskKind, TaskSpec, Termination};
pub use task_batch::{Autoreset, StepOut, TaskBatch};
