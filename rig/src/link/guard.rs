//! Who a side of the link listens to: the authenticated session.
//!
//! MAVLink 2's message signing is the model. Every frame carries a seal
//! (link id, 48-bit timestamp, truncated HMAC-SHA256 under the pre-shared
//! key, [`crate::link::key`]). A signed side accepts only frames whose MAC
//! verifies and whose timestamp is above the newest it accepted: a frame
//! recorded and sent again (a replay) is refused, whoever sends it.
//!
//! The rig side adds the session: the first authentic frame from an idle
//! rig opens it for its source address, and until the rig ends it (the
//! host went quiet) the rig takes frames from that address only and sends
//! its readings there only. Another host is told who holds the session
//! ([`Refusal`]); a sender without the key is told that its frames do not
//! authenticate. Refusals go out at most every [`REFUSAL_EVERY`] to one
//! sender, so a flood of forged frames cannot turn the rig into a
//! reflector.
//!
//! Unsigned mode is for a rig on a private cable: it checks no MAC and no
//! timestamp, but the rig's session still holds one address. A signed rig
//! refuses unsigned frames; a signed host drops unsigned readings.

use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

use crate::error::{Error, Result};
use crate::link::clock::Clock;
use crate::link::frames::{Message, Received, Refusal, RefusalReason, Seal, TIMESTAMP_MAX};
use crate::link::key::{default_key_path, find_or_make_key, read_key_file, Key};

/// How often at most the rig sends a refusal to one sender.
pub const REFUSAL_EVERY: Duration = Duration::from_millis(100);
/// How many senders' last refusals the rig remembers.
pub const REFUSAL_SOURCES: usize = 16;

/// Where a frame came from: an address (UDP), or `None` (a serial line,
/// which has one peer).
pub type Source = Option<SocketAddr>;

/// Signed with a key, or unsigned (a private cable only).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    Signed(Key),
    Unsigned,
}

impl Security {
    pub fn key(&self) -> Option<&Key> {
        match self {
            Security::Signed(k) => Some(k),
            Security::Unsigned => None,
        }
    }

    /// What both sides print at start-up.
    pub fn describe(&self) -> String {
        match self {
            Security::Signed(k) => format!("signed (HMAC-SHA256, key fingerprint {})", k.fingerprint()),
            Security::Unsigned => "UNSIGNED: no authentication, anyone who can reach the rig can drive it (a private cable only)".into(),
        }
    }
}

/// Which side of the link a guard keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Host,
    Rig,
}

/// What a guard turned away, since its link opened.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rejected {
    /// Signed frames whose MAC did not verify (another key, forged).
    pub unauthenticated: u64,
    /// Unsigned frames to a signed side.
    pub unsigned: u64,
    /// Authentic frames whose timestamp was not above the newest (replays).
    pub replayed: u64,
    /// Authentic frames from a host other than the session's (rig side).
    pub foreign: u64,
    /// Refusals the rig sent.
    pub refusals_sent: u64,
}

impl Rejected {
    /// Frames turned away.
    pub fn frames(&self) -> u64 {
        self.unauthenticated + self.unsigned + self.replayed + self.foreign
    }

    /// Frames that did not authenticate (unsigned or a wrong MAC): an
    /// impostor, a flood, or another key. A replay is not counted: a link
    /// that duplicates datagrams makes those.
    pub fn unauthentic(&self) -> u64 {
        self.unauthenticated + self.unsigned
    }
}

/// What to do with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Accept,
    Drop,
    /// Drop it and tell its sender why.
    Refuse(Refusal),
}

/// One side's security, seal stamps and (rig side) session.
#[derive(Debug)]
pub struct Guard {
    security: Security,
    role: Role,
    link_id: u8,
    /// Timestamp units (10 us) of the clock's zero.
    stamp_base: u64,
    last_sent: u64,
    newest_in: Option<u64>,
    /// The session's holder (rig side).
    holder: Option<Source>,
    pub rejected: Rejected,
    /// The last refusal a host received, and whether it authenticated.
    pub refusal: Option<(Refusal, bool)>,
    /// The last refusal to each recent sender.
    refused: Vec<(Source, Duration)>,
}

/// 10 us units from 2015-01-01 (MAVLink 2's epoch) to the Unix epoch's `now`.
fn wall_units() -> u64 {
    const EPOCH_2015_S: u64 = 1_420_070_400;
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    (now.saturating_sub(Duration::from_secs(EPOCH_2015_S)).as_micros() / 10) as u64
}

fn units(d: Duration) -> u64 {
    (d.as_micros() / 10) as u64
}

impl Guard {
    /// A guard on `clock`: its timestamps are wall-clock time (so that a
    /// host started later stamps above an earlier one) on a real clock,
    /// and the virtual time itself on a simulated one (so that a seed
    /// replays a run).
    pub fn new(security: Security, role: Role, clock: &dyn Clock) -> Guard {
        let stamp_base = if clock.is_virtual() { 0 } else { wall_units().saturating_sub(units(clock.now())) };
        let link_id = match role {
            Role::Host => 1,
            Role::Rig => 0,
        };
        Guard {
            security,
            role,
            link_id,
            stamp_base,
            last_sent: 0,
            newest_in: None,
            holder: None,
            rejected: Rejected::default(),
            refusal: None,
            refused: Vec::new(),
        }
    }

    pub fn security(&self) -> &Security {
        &self.security
    }

    pub fn role(&self) -> Role {
        self.role
    }

    /// The session's holder (rig side; `None`: no session).
    pub fn holder(&self) -> Option<Source> {
        self.holder
    }

    /// The seal of the next frame sent at `now`: a timestamp above the last.
    pub fn stamp(&mut self, now: Duration) -> Seal {
        let t = self.stamp_base.saturating_add(units(now)).max(self.last_sent + 1).min(TIMESTAMP_MAX);
        self.last_sent = t;
        Seal { signed: self.security.key().is_some(), link_id: self.link_id, timestamp: t }
    }

    /// Judges a received frame from `source`.
    pub fn admit(&mut self, r: &Received, source: Source) -> Verdict {
        if let Message::Refusal(f) = r.frame.msg {
            if self.role == Role::Host {
                self.refusal = Some((f, r.authentic));
            }
            return Verdict::Drop;
        }
        if self.security.key().is_some() {
            if !r.seal.signed {
                self.rejected.unsigned += 1;
                return self.refuse_stranger(source, RefusalReason::UnsignedRefused);
            }
            if !r.authentic {
                self.rejected.unauthenticated += 1;
                return self.refuse_stranger(source, RefusalReason::Unauthenticated);
            }
        }
        if let (Role::Rig, Some(h)) = (self.role, self.holder) {
            if h != source {
                self.rejected.foreign += 1;
                return Verdict::Refuse(Refusal { reason: RefusalReason::SessionHeld, holder: h });
            }
        }
        if self.security.key().is_some() && self.newest_in.is_some_and(|n| r.seal.timestamp <= n) {
            self.rejected.replayed += 1;
            return self.refuse_stranger(source, RefusalReason::Stale);
        }
        if self.role == Role::Rig && self.holder.is_none() {
            self.holder = Some(source);
        }
        if r.seal.signed {
            self.newest_in = Some(r.seal.timestamp);
        }
        Verdict::Accept
    }

    /// A rig refuses a sender that is not the session's holder (the
    /// holder's own damaged or forged frames are dropped without a word:
    /// a refusal to the holder's address could only confuse it).
    fn refuse_stranger(&self, source: Source, reason: RefusalReason) -> Verdict {
        match (self.role, self.holder) {
            (Role::Rig, Some(h)) if h == source => Verdict::Drop,
            (Role::Rig, h) => Verdict::Refuse(Refusal { reason, holder: h.flatten() }),
            (Role::Host, _) => Verdict::Drop,
        }
    }

    /// Whether a refusal may go out to `to` at `now`: at most one per
    /// [`REFUSAL_EVERY`] to each of the last [`REFUSAL_SOURCES`] senders.
    /// Only a frame that decodes (34 bytes or more) earns one, so a
    /// refusal (54 bytes) amplifies a spoofed flood less than twice.
    pub fn may_refuse(&mut self, to: Source, now: Duration) -> bool {
        if let Some(i) = self.refused.iter().position(|(s, _)| *s == to) {
            if now < self.refused[i].1 + REFUSAL_EVERY {
                return false;
            }
            self.refused.remove(i);
        }
        if self.refused.len() >= REFUSAL_SOURCES {
            self.refused.remove(0);
        }
        self.refused.push((to, now));
        self.rejected.refusals_sent += 1;
        true
    }

    /// Ends the rig's session: the next authentic frame opens a new one.
    pub fn end_session(&mut self) {
        self.holder = None;
    }
}

/// The security a side runs with, from its options: `--unsigned`, or the
/// key file `--key` names, or the default key file ([`default_key_path`]);
/// `make_missing` makes the default one if there is none (the virtual
/// rig: the first one on a machine makes the key its hosts then find).
/// Returns it with the line the side prints at start-up.
pub fn choose_security(key: Option<&Path>, unsigned: bool, make_missing: bool) -> Result<(Security, String)> {
    if unsigned {
        if key.is_some() {
            return Err(Error::config("--unsigned", "conflicts with --key: a link is signed or unsigned"));
        }
        return Ok((Security::Unsigned, format!("link: {}", Security::Unsigned.describe())));
    }
    let path = key.map(Path::to_path_buf).unwrap_or_else(default_key_path);
    let (k, made) = if key.is_none() && make_missing {
        find_or_make_key(&path)?
    } else if !path.exists() {
        return Err(Error::config(
            format!("key file {}", path.display()),
            "does not exist: make one with `cartpend-rig keygen` (the rig needs the same file), name one with --key, or pass --unsigned for a rig on a private cable",
        ));
    } else {
        (read_key_file(&path)?, false)
    };
    let made = if made { " (made now: give the hosts this file)" } else { "" };
    let s = Security::Signed(k);
    let line = format!("link: {}, key file {}{made}", s.describe(), path.display());
    Ok((s, line))
}
