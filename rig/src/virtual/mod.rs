//! The virtual rig: the env-core simulator behind the wire protocol, as the
//! rig's I/O bridge is specified to behave (docs/rig-protocol.md), and the
//! simulated link it is served over in virtual time. TigerBeetle's state
//! machine beside its simulated network: the machine runs from wake to
//! wake, on the real clock ([`serve`]) or inside the host's clock waits
//! ([`world`]). It stands on the link layer and knows nothing of the host.
//!
//! - [`config`], [`dice`]: what it simulates and the faults it injects;
//! - [`rig_episode`], [`assistant`], [`machine`]: the rig side of an
//!   episode, the person at the rig, the machine that serves episodes;
//! - [`serve`]: the machine in real time;
//! - [`net`], [`spec`], [`world`]: the simulated link, the `sim://` spec,
//!   and the world the host's virtual clock runs;
//! - [`attacker`]: a third party on the simulated link (the harness's).

pub(crate) mod assistant;
pub(crate) mod attacker;
pub(crate) mod config;
pub(crate) mod dice;
pub(crate) mod machine;
pub(crate) mod net;
pub(crate) mod rig_episode;
pub(crate) mod serve;
pub(crate) mod spec;
pub(crate) mod world;
