//! The virtual rig's configuration: the profile it simulates, its start,
//! and the faults it injects on purpose, each checked with its field named.

use env_core::{Batch, Model, Profile, Scenario};

use crate::check::{above, count, int_within, time_opt, within, MAX_SECONDS};
use crate::convert::RawToObservation;
use crate::error::{Error, Result};
use crate::link::guard::Security;
use crate::model::check_model;

/// Faults the virtual rig injects on purpose. Times are seconds since the
/// episode started (the host's first heartbeat).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultPlan {
    /// Probability of dropping each outgoing sensor frame and each incoming command.
    pub loss_probability: f64,
    /// Extra delay of every outgoing sensor frame, s.
    pub delay_s: f64,
    /// Uniform random extra delay in [0, jitter_s] on top, s.
    pub jitter_s: f64,
    /// Add `spike_rad` to the angle reading of the one sample at this time.
    pub spike_at_s: Option<f64>,
    pub spike_rad: f64,
    /// From this time on the link is gone: nothing is sent or read (the
    /// simulation runs on, and the watchdog zeroes the motor).
    pub disconnect_at_s: Option<f64>,
    /// From this time on no sensor frames are sent; commands are still read.
    pub silence_at_s: Option<f64>,
    /// From this time on every outgoing frame is damaged (one byte flipped).
    pub malformed_at_s: Option<f64>,
    /// At this time the pendulum is put upright at rest (a person lifting it
    /// into the policy's range, for the start-up sequence).
    pub lift_at_s: Option<f64>,
    /// A helper at the rig between runs: whenever the motor has been
    /// disabled for this long with the pendulum not upright, it is put
    /// upright at rest (as a person does before the next balancing
    /// episode); a cart stranded beyond the soft limit for
    /// `ASSIST_PUSH_AFTER_S` is pushed back 5 cm inside it (homing and
    /// centring need that on a rig whose switch cuts the motor). Keep it
    /// longer than a full start-up's rest and re-zero, which need the
    /// pendulum hanging: four swing periods, about 6 s on the report's rig,
    /// plus the time a swing takes to die down.
    pub assist_after_s: Option<f64>,
    pub seed: u64,
}

/// Largest encoder offset, counts: leaves more than 1e9 counts of an i32
/// (the wire's field) for the rail itself.
pub const MAX_ENCODER_OFFSET: i64 = 1_000_000_000;

#[derive(Debug, Clone)]
pub struct VirtualRigConfig {
    pub profile: Profile,
    pub scenario: Scenario,
    pub seed: u64,
    /// The episode ends (and the rig waits for a new host) after this long.
    pub max_episode_s: f64,
    /// Periods without a command before the watchdog zeroes the output.
    pub watchdog_periods: u64,
    /// Encoder count at the track centre (a real encoder counts from wherever it powered up).
    pub encoder_offset_counts: i64,
    pub faults: FaultPlan,
    /// Episodes to serve before returning (None: until stopped).
    pub max_episodes: Option<u32>,
    /// Give up waiting for a host after this long (None: wait forever).
    pub idle_timeout_s: Option<f64>,
    /// SCHED_FIFO priority of the rig thread (0: normal scheduling).
    pub realtime_priority: i32,
    /// Signed (its key) or unsigned. `new` makes it unsigned, for a rig
    /// in this process that tests talk to; `cartpend-rig virtual-rig`
    /// signs unless started with `--unsigned`, and `sim://` signs.
    pub security: Security,
}

impl VirtualRigConfig {
    pub fn new(profile: Profile) -> Self {
        VirtualRigConfig {
            profile,
            scenario: Scenario::default(),
            seed: 0,
            max_episode_s: 3600.0,
            watchdog_periods: 3,
            encoder_offset_counts: 0,
            faults: FaultPlan::default(),
            max_episodes: None,
            idle_timeout_s: None,
            realtime_priority: 70,
            security: Security::Unsigned,
        }
    }
}

impl FaultPlan {
    /// Refuses probabilities outside [0, 1] and non-finite or negative
    /// times, naming the option (a NaN time never comes, a NaN spike is no spike).
    pub fn validate(&self) -> Result<()> {
        within("loss (loss_probability)", self.loss_probability, 0.0, 1.0, "")?;
        within("delay (delay_s)", self.delay_s, 0.0, 10.0, "s")?;
        within("jitter (jitter_s)", self.jitter_s, 0.0, 10.0, "s")?;
        time_opt("spike_at (spike_at_s)", self.spike_at_s, MAX_SECONDS)?;
        within("spike_rad", self.spike_rad, -10.0, 10.0, "rad")?;
        time_opt("disconnect_at (disconnect_at_s)", self.disconnect_at_s, MAX_SECONDS)?;
        time_opt("silence_at (silence_at_s)", self.silence_at_s, MAX_SECONDS)?;
        time_opt("malformed_at (malformed_at_s)", self.malformed_at_s, MAX_SECONDS)?;
        time_opt("lift_at (lift_at_s)", self.lift_at_s, MAX_SECONDS)?;
        if let Some(a) = self.assist_after_s {
            above("assist (assist_after_s)", a, 0.0, MAX_SECONDS, "s")?;
        }
        Ok(())
    }
}

/// Refuses an initial state off the rail or not finite
/// (`--initial 100,0,0,0` would start the cart 100 m down a 0.77 m rail).
pub fn check_initial(s: [f64; 4], model: &Model) -> Result<()> {
    let rail = model.rail_half_length_m;
    within("initial x", s[0], -rail, rail, "m (on the rail: rig.rail_half_length_m)")?;
    within("initial x_dot", s[1], -10.0, 10.0, "m/s")?;
    within("initial theta", s[2], -10.0, 10.0, "rad")?;
    within("initial theta_dot", s[3], -100.0, 100.0, "rad/s")?;
    Ok(())
}

impl VirtualRigConfig {
    /// Checks every bound and time of the configuration and compiles the
    /// rig's model; a bad profile or option is refused before anything is
    /// served (or announced).
    pub fn validate(&self) -> Result<Model> {
        self.faults.validate()?;
        above("max_episode_s", self.max_episode_s, 0.0, MAX_SECONDS, "s")?;
        count("watchdog_periods", self.watchdog_periods, 1, 1000)?;
        if let Some(n) = self.max_episodes {
            count("episodes (max_episodes)", n as u64, 1, u32::MAX as u64)?;
        }
        // The wire's encoder field is an i32: the offset plus the counts of
        // the whole rail must fit it (5e9 wrapped, and the host read x = -1.4e6 m).
        int_within("encoder_offset (encoder_offset_counts)", self.encoder_offset_counts, -MAX_ENCODER_OFFSET, MAX_ENCODER_OFFSET, "counts")?;
        if let Some(t) = self.idle_timeout_s {
            above("idle_timeout (idle_timeout_s)", t, 0.0, MAX_SECONDS, "s")?;
        }
        let model = self.episode_batch(0)?.slot(0).model;
        // Each episode is its own draw of the profile: check the first
        // DRAWS_CHECKED before serving any (each later one checks itself).
        for index in 1..self.max_episodes.map_or(DRAWS_CHECKED, |n| u64::from(n).min(DRAWS_CHECKED)) {
            self.episode_batch(index)?;
        }
        Ok(model)
    }

    /// Episode `index`'s seed (its draw of the profile, its start).
    pub(crate) fn episode_seed(&self, index: u64) -> u64 {
        self.seed.wrapping_add(index)
    }

    /// Episode `index`'s simulated rig, refused when its draw of the
    /// profile's `[randomize]` table (or of its start) leaves a bound the
    /// rig needs. Why every draw: each episode is a rig of its own, and
    /// checking only the first served later ones that no deployment would
    /// accept (issue 34).
    pub(crate) fn episode_batch(&self, index: u64) -> Result<Batch> {
        let batch = Batch::new(self.profile.clone(), self.scenario.clone(), 1, self.episode_seed(index))?;
        match check_draw(&batch) {
            Ok(()) => Ok(batch),
            Err(e) if index == 0 => Err(e),
            Err(e) => Err(in_episode(index, e)),
        }
    }
}

/// How many episodes' draws [`VirtualRigConfig::validate`] checks up front.
pub const DRAWS_CHECKED: u64 = 256;

/// Every bound the virtual rig needs of one draw's model and start.
fn check_draw(batch: &Batch) -> Result<()> {
    let model = batch.slot(0).model;
    check_initial(batch.state(0).to_array(), &model)?;
    if model.amp.command_delay_samples < 1 {
        return Err(Error::Unsupported(
            "the virtual rig needs the profile's `delay` effect with command_delay_samples >= 1: \
             the rig latches a command at the tick after it arrives"
                .into(),
        ));
    }
    check_model(&model)?;
    RawToObservation::new(&model, Default::default())?;
    Ok(())
}

/// `e`, said of episode `index`'s draw (numbered from 1, as the host counts).
fn in_episode(index: u64, e: Error) -> Error {
    let whose = format!("episode {}'s draw of the profile's [randomize] table", index + 1);
    match e {
        Error::Config { field, message } => Error::Config { field, message: format!("{message} (in {whose})") },
        other => Error::Unsupported(format!("{whose}: {other}")),
    }
}
