//! A third party on the simulated link (the harness's attacker): it puts
//! garbage, forged, replayed and spoofed-source frames on the wire, or is a
//! second host that holds the key, on a schedule drawn from a seed. What
//! it must never achieve is checked by the simulation harness: a command
//! of its own latched, the host stopped by it without a stop that names
//! it, the session's readings in its inbox.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::time::Duration;

use crate::link::frames::{encode_sealed, CommandFrame, Frame, Message, SensorFrame, Seal, SYNC, PROTOCOL_VERSION};
use crate::link::key::Key;
use super::dice::Dice;
use super::net::{Net, Side, HOST_ADDR, RIG_ADDR};

/// The attacker's own address.
pub const ATTACKER_ADDR: SocketAddr = SocketAddr::new(IpAddr::V4(Ipv4Addr::new(10, 0, 0, 66)), 6666);
/// A second host's (one that holds the key).
pub const SECOND_HOST_ADDR: SocketAddr = SocketAddr::new(IpAddr::V4(Ipv4Addr::new(10, 0, 0, 7)), 40007);
/// The first sequence number of the attacker's forged commands: far above
/// any a short run's host reaches, so that a latched one is recognised.
pub const FORGED_SEQ: u32 = 10_000_000;

/// What the third party does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttackKind {
    /// Random bytes (half of them behind a valid sync and version), to
    /// both ends, from its own address or spoofing the other end's.
    Garbage,
    /// Enabling commands at full set-point and wild readings, unsigned or
    /// signed with another key, from its own address or a spoofed one.
    Forged,
    /// Frames recorded off the wire, sent again to where they went, from
    /// its own address or their original source.
    Replay,
    /// A second host with the right key: heartbeats and enabling commands
    /// from its own address, while the session is held.
    SecondHost,
}

/// One attack: `kind` every `every_s` from `at_s` to `until_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attack {
    pub kind: AttackKind,
    pub at_s: f64,
    pub every_s: f64,
    pub until_s: f64,
}

/// The third party: its schedule and what it needs to forge.
pub(crate) struct Attacker {
    attacks: Vec<(Attack, Duration)>,
    dice: Dice,
    /// The session's key (the second host holds it) and another.
    right: Key,
    wrong: Key,
    seq: u32,
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s.max(0.0))
}

impl Attacker {
    pub(crate) fn new(attacks: &[Attack], right: Key, seed: u64) -> Attacker {
        let wrong = Key::for_simulation(!seed);
        Attacker { attacks: attacks.iter().map(|a| (*a, secs(a.at_s))).collect(), dice: Dice(seed ^ 0xA77AC4), right, wrong, seq: FORGED_SEQ }
    }

    /// When it acts next (`None`: its schedule is over).
    pub(crate) fn next_at(&self) -> Option<Duration> {
        self.attacks.iter().map(|(_, t)| *t).min()
    }

    /// Runs the attacks due at `now`.
    pub(crate) fn act(&mut self, now: Duration, net: &mut Net) {
        let mut i = 0;
        while i < self.attacks.len() {
            let (a, t) = self.attacks[i];
            if t > now {
                i += 1;
                continue;
            }
            self.one(a.kind, now, net);
            let next = t + secs(a.every_s.max(1e-4));
            if next.as_secs_f64() > a.until_s {
                self.attacks.remove(i);
            } else {
                self.attacks[i].1 = next;
                i += 1;
            }
        }
    }

    fn coin(&mut self) -> bool {
        self.dice.next_f64() < 0.5
    }

    fn one(&mut self, kind: AttackKind, now: Duration, net: &mut Net) {
        match kind {
            AttackKind::Garbage => {
                let to_rig = self.coin();
                let bytes = self.garbage();
                let from = if to_rig { if self.coin() { HOST_ADDR } else { ATTACKER_ADDR } } else { RIG_ADDR };
                net.inject(if to_rig { Side::Rig } else { Side::Host }, from, &bytes, now);
            }
            AttackKind::Forged => self.forge(now, net),
            AttackKind::Replay => {
                if net.wire.is_empty() {
                    return;
                }
                let i = (self.dice.next_f64() * net.wire.len() as f64) as usize % net.wire.len();
                let (to, bytes) = net.wire[i].clone();
                let own = self.coin();
                let from = match (own, to) {
                    (true, _) => ATTACKER_ADDR,
                    (false, Side::Rig) => HOST_ADDR,
                    (false, Side::Host) => RIG_ADDR,
                };
                net.inject(to, from, &bytes, now);
            }
            AttackKind::SecondHost => {
                let cmd = self.enabling();
                let f = self.frame(now, cmd);
                let msg = if self.coin() { Frame { msg: Message::Heartbeat, ..f } } else { f };
                let b = encode_sealed(&msg, self.seal(now, true), Some(&self.right));
                net.inject(Side::Rig, SECOND_HOST_ADDR, &b, now);
            }
        }
    }

    fn garbage(&mut self) -> Vec<u8> {
        let n = 1 + (self.dice.next_f64() * 60.0) as usize;
        let mut b: Vec<u8> = (0..n).map(|_| (self.dice.next_f64() * 256.0) as u8).collect();
        if self.coin() && n >= 3 {
            b[..2].copy_from_slice(&SYNC);
            b[2] = PROTOCOL_VERSION;
        }
        b
    }

    fn enabling(&mut self) -> Message {
        Message::Command(CommandFrame { set_point_code: 30_000, enable: true, sensor_seq: (self.dice.next_f64() * 1e4) as u32 })
    }

    fn frame(&mut self, now: Duration, msg: Message) -> Frame {
        self.seq = self.seq.wrapping_add(1);
        Frame { seq: self.seq, time_us: now.as_micros() as u64, msg }
    }

    /// A seal far in the future (as a forger would pick, to beat any
    /// replay check), or the present.
    fn seal(&mut self, now: Duration, honest: bool) -> Seal {
        let t = (now.as_micros() / 10) as u64 + 1;
        Seal { signed: true, link_id: 1, timestamp: if honest { t } else { t + (1 << 40) } }
    }

    /// A forged command to the rig, or a forged reading to the host.
    fn forge(&mut self, now: Duration, net: &mut Net) {
        let to_rig = self.coin();
        let msg = if to_rig {
            self.enabling()
        } else {
            let wild = (self.dice.next_f64() * 1e6) as i32;
            Message::Sensor(SensorFrame {
                encoder_counts: wild,
                adc_angle_code: -wild,
                amp_readback_code: 0,
                latched_set_point_code: 0,
                command_seq: 0,
                status: 0,
                fault: crate::link::frames::FaultCode::None,
            })
        };
        let f = self.frame(now, msg);
        let signed = self.coin();
        let seal = Seal { signed, ..self.seal(now, false) };
        let b = encode_sealed(&f, seal, signed.then_some(&self.wrong));
        let from = match (to_rig, self.coin()) {
            (true, true) => HOST_ADDR,
            (true, false) => ATTACKER_ADDR,
            (false, _) => RIG_ADDR,
        };
        net.inject(if to_rig { Side::Rig } else { Side::Host }, from, &b, now);
    }
}
