//! The stages of the start-up sequence, by name: what the start-up
//! machine ([`crate::startup::machine`]) runs through, what its errors and
//! the session's events name. On its own, below everything, so that the
//! crate's error type can name a stage without reaching into the start-up.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    CheckSensors,
    CheckSigns,
    HomePlus,
    HomeMinus,
    Centre,
    WaitAtRest,
    ReZero,
    WaitInRange,
    Ready,
}

impl Stage {
    /// What the stage does, and what it needs from a person at the rig.
    pub fn describe(&self) -> &'static str {
        match self {
            Stage::CheckSensors => "checking the sensor frames",
            Stage::CheckSigns => "sign check: a short current pulse each way (keep clear of the cart)",
            Stage::HomePlus => "homing: driving slowly to the + soft-limit switch",
            Stage::HomeMinus => {
                "homing: driving slowly to the - soft-limit switch \
                 (if the switch cut the motor, push the cart back inside by hand)"
            }
            Stage::Centre => "centring the cart slowly (if it stands beyond a switch, push it back inside)",
            Stage::WaitAtRest => "waiting for the pendulum to hang at rest (steady it by hand to speed this up)",
            Stage::ReZero => "re-zeroing the angle",
            Stage::WaitInRange => "bring the pendulum up into the policy's range and hold it there",
            Stage::Ready => "ready",
        }
    }
}
