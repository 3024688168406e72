//! The virtual rig in real time: its machine run on the real clock over a
//! real transport, on a thread of its own if asked.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::Result;
use crate::link::clock::RealClock;
use crate::link::framed::Link;
use crate::link::guard::Role;
use crate::link::transport::Transport;
use super::config::VirtualRigConfig;
use super::machine::RigMachine;
use super::rig_episode::EpisodeRecord;

/// Serves the simulator on `transport` until `stop` is set, the episode
/// limit is reached, or no host came within the idle timeout.
pub fn serve_virtual_rig(config: &VirtualRigConfig, transport: Box<dyn Transport>, stop: Arc<AtomicBool>) -> Result<Vec<EpisodeRecord>> {
    let mut machine = RigMachine::new(config.clone())?;
    if config.realtime_priority > 0 {
        if let Err(e) = crate::timing::make_realtime(config.realtime_priority) {
            eprintln!("warning: {e}");
        }
    }
    let clock = RealClock::new();
    let mut link = Link::secured(transport, clock.clone(), config.security.clone(), Role::Rig);
    while !machine.finished() {
        let w = machine.next_wake(clock.now());
        if w.precise {
            clock.sleep_until(w.at);
        } else {
            clock.sleep(w.at.saturating_sub(clock.now()));
        }
        machine.wake(clock.now(), &mut link, stop.load(Ordering::Relaxed))?;
    }
    Ok(machine.episodes)
}

/// Starts [`serve_virtual_rig`] on its own thread.
pub fn spawn_virtual_rig(
    config: VirtualRigConfig,
    transport: Box<dyn Transport>,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<Result<Vec<EpisodeRecord>>> {
    std::thread::Builder::new()
        .name("virtual-rig".into())
        .spawn(move || serve_virtual_rig(&config, transport, stop))
        .expect("spawn virtual-rig thread")
}
