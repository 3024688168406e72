//! The virtual rig: the env-core simulator served behind the wire protocol,
//! in real time, with the rig-side watchdog and fault injection.
//!
//! It behaves as the rig's I/O bridge is specified to (docs/rig-protocol.md):
//! every period it latches the newest command, samples the sensors and sends
//! one sensor frame. The simulator's step stands for the period that just
//! ended, so the profile's one-sample command delay is the latch: a command
//! answering frame k is latched at tick k+1 and drives the motor until k+2.

use std::time::Duration;

use crate::convert::AmpCoding;
use crate::error::Result;
use crate::link::framed::Link;
use super::config::VirtualRigConfig;
use super::rig_episode::{link_err, Episode, EpisodeRecord};

/// When the rig machine wants to run next.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wake {
    pub at: Duration,
    /// A tick or a release (wait precisely), or an idle poll (sleep coarsely).
    pub precise: bool,
}

/// How often an idle rig looks for a host.
const IDLE_POLL: Duration = Duration::from_micros(500);

/// The virtual rig as a machine driven by time: [`RigMachine::next_wake`]
/// says when it must run, [`RigMachine::wake`] runs it at that time. The
/// real `serve_virtual_rig` sleeps on the real clock between wakes; the simulation
/// (`Sim`, in virtual time) runs it from inside the host's clock waits.
pub struct RigMachine {
    config: VirtualRigConfig,
    coding: AmpCoding,
    idle_since: Option<Duration>,
    /// When an idle rig looks for a host next.
    idle_poll_at: Duration,
    episode: Option<Box<Episode>>,
    pub episodes: Vec<EpisodeRecord>,
    finished: bool,
}

impl RigMachine {
    pub fn new(config: VirtualRigConfig) -> Result<RigMachine> {
        let model = config.validate()?;
        let coding = AmpCoding::from_model(&model)?;
        Ok(RigMachine { config, coding, idle_since: None, idle_poll_at: Duration::ZERO, episode: None, episodes: Vec::new(), finished: false })
    }

    /// Served all its episodes, or no host came within the idle timeout.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// The episode running now, if any (the harness reads its true state).
    pub fn current(&self) -> Option<&EpisodeRecord> {
        self.episode.as_ref().map(|e| &e.rec)
    }

    pub fn next_wake(&self, now: Duration) -> Wake {
        match &self.episode {
            Some(e) => Wake { at: e.next_wake_at(), precise: true },
            None => Wake { at: self.idle_poll_at.max(now.saturating_sub(IDLE_POLL)), precise: false },
        }
    }

    /// Runs what is due at `now`: an idle poll, delayed frames, a tick.
    pub fn wake(&mut self, now: Duration, link: &mut Link, stop: bool) -> Result<()> {
        if stop {
            self.end_episode(link);
            self.finished = true;
            return Ok(());
        }
        match self.episode.as_mut() {
            None => self.idle(now, link),
            Some(e) => {
                e.release_due(now, link);
                if now >= e.tick_at() && e.tick(now, link, &self.coding, &self.config)? {
                    self.end_episode(link);
                    self.idle_since = Some(now);
                    self.finished = self.config.max_episodes.is_some_and(|m| self.episodes.len() as u32 >= m);
                }
                Ok(())
            }
        }
    }

    /// Ends the episode and its session: the next host may open one.
    fn end_episode(&mut self, link: &mut Link) {
        link.end_session();
        if let Some(mut e) = self.episode.take() {
            e.rec.rejected = link.guard.rejected;
            self.episodes.push(e.rec);
        }
    }

    /// Waits for a host: any valid frame starts an episode, whose first tick is now.
    fn idle(&mut self, now: Duration, link: &mut Link) -> Result<()> {
        let since = *self.idle_since.get_or_insert(now);
        self.idle_poll_at = now + IDLE_POLL;
        let mut frames = Vec::new();
        link.poll(&mut frames).map_err(link_err)?;
        if frames.is_empty() {
            let timed_out = self.config.idle_timeout_s.is_some_and(|t| (now - since).as_secs_f64() > t);
            if timed_out && self.episodes.is_empty() {
                self.finished = true;
            }
            return Ok(());
        }
        let mut e = Box::new(Episode::new(&self.config, self.episodes.len() as u64, now)?);
        if e.tick(now, link, &self.coding, &self.config)? {
            link.end_session();
            self.episodes.push(e.rec);
        } else {
            self.episode = Some(e);
        }
        Ok(())
    }
}
