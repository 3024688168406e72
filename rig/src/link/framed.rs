//! A framed link: a [`Transport`], the frame [`Decoder`] and the clock of
//! the side that holds it. Frames in, frames out, and the time they are
//! stamped and waited with: what the host loop, the start-up and the
//! virtual rig each hold, whichever transport is underneath. Its
//! [`Guard`] seals what goes out and judges what comes in: a frame that
//! does not authenticate, or comes from a host outside the rig's session,
//! never reaches the loops.

use std::io;
use std::sync::Arc;
use std::time::Duration;

use crate::link::clock::{Clock, RealClock};
use crate::link::frames::{encode_sealed, Decoder, Frame, FrameBytes, Message, Received, Refusal, PROTOCOL_VERSION};
use crate::link::guard::{Guard, Role, Security, Source, Verdict};
use crate::link::transport::Transport;

/// Transport plus decoder plus the clock of the side that holds it:
/// frames in, frames out, and the time they are stamped and waited with.
pub struct Link {
    pub transport: Box<dyn Transport>,
    pub decoder: Decoder,
    seq: u32,
    clock: Arc<dyn Clock>,
    buf: [u8; 2048],
    pub guard: Guard,
}

impl Link {
    /// A host's unsigned link on this machine's real clock (starting now).
    pub fn new(transport: Box<dyn Transport>) -> Self {
        Link::with_clock(transport, RealClock::new())
    }

    /// A host's unsigned link on `clock` (a simulated one, for the simulated link).
    pub fn with_clock(transport: Box<dyn Transport>, clock: Arc<dyn Clock>) -> Self {
        Link::secured(transport, clock, Security::Unsigned, Role::Host)
    }

    /// A link of `role` on `clock` with `security`.
    pub fn secured(transport: Box<dyn Transport>, clock: Arc<dyn Clock>, security: Security, role: Role) -> Self {
        let guard = Guard::new(security.clone(), role, clock.as_ref());
        Link { transport, decoder: Decoder::with_key(security.key().cloned()), seq: 0, clock, buf: [0; 2048], guard }
    }

    /// The clock this side's loops run on.
    pub fn clock(&self) -> Arc<dyn Clock> {
        self.clock.clone()
    }

    /// Microseconds on this side's clock.
    pub fn now_us(&self) -> u64 {
        self.clock.now().as_micros() as u64
    }

    /// Sends a message with the next sequence number; returns that number.
    pub fn send(&mut self, msg: Message) -> io::Result<u32> {
        self.seq = self.seq.wrapping_add(1).max(1);
        let f = Frame { seq: self.seq, time_us: self.now_us(), msg };
        let bytes = self.seal(&f);
        self.transport.send(&bytes)?;
        Ok(self.seq)
    }

    /// Encodes `frame` with this side's next seal (signed if it has a key).
    pub fn seal(&mut self, frame: &Frame) -> FrameBytes {
        let seal = self.guard.stamp(self.clock.now());
        encode_sealed(frame, seal, self.guard.security().key())
    }

    /// Sends raw bytes (fault injection).
    pub fn send_raw(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.transport.send(bytes)
    }

    /// Every valid frame that has arrived, in order of arrival.
    pub fn poll(&mut self, out: &mut Vec<Frame>) -> io::Result<()> {
        loop {
            let n = self.transport.try_recv(&mut self.buf)?;
            if n == 0 {
                break;
            }
            let source = self.transport.source();
            if self.transport.is_datagram() {
                // Exactly one frame per datagram, or none (docs/rig-protocol.md).
                if let Some(r) = self.decoder.datagram(&self.buf[..n]) {
                    self.admit(r, source, out);
                }
                continue;
            }
            self.decoder.push(&self.buf[..n]);
            while let Some(r) = self.decoder.next_received() {
                self.admit(r, source, out);
            }
        }
        Ok(())
    }

    /// A decoded frame past the guard: into `out`, dropped, or refused.
    fn admit(&mut self, r: Received, source: Source, out: &mut Vec<Frame>) {
        match self.guard.admit(&r, source) {
            Verdict::Accept => {
                if self.guard.role() == Role::Rig && self.guard.holder() == Some(source) {
                    self.transport.set_peer(source);
                }
                out.push(r.frame);
            }
            Verdict::Drop => {}
            Verdict::Refuse(why) => self.refuse(why, source),
        }
    }

    /// Tells `source` why the rig refuses it (at most every `REFUSAL_EVERY`).
    fn refuse(&mut self, why: Refusal, source: Source) {
        if !self.guard.may_refuse(source, self.clock.now()) {
            return;
        }
        self.seq = self.seq.wrapping_add(1).max(1);
        let f = Frame { seq: self.seq, time_us: self.now_us(), msg: Message::Refusal(why) };
        let bytes = self.seal(&f);
        // A refusal that cannot go out changes nothing for the session.
        let _ = self.transport.send_to(&bytes, source);
    }

    /// Ends the rig's session: readings go nowhere until a host opens the next.
    pub fn end_session(&mut self) {
        self.guard.end_session();
        self.transport.set_peer(None);
    }

    /// Why a silent rig may be silent, from what this side turned away: a
    /// refusal, another protocol version, frames that did not authenticate.
    /// Empty when nothing was turned away.
    pub fn silence_note(&self) -> String {
        let mut notes = Vec::new();
        if let Some((r, authentic)) = self.guard.refusal {
            notes.push(format!("{r}{}", if authentic { "" } else { " (the refusal itself did not authenticate)" }));
        }
        if let Some(v) = self.decoder.other_version {
            notes.push(format!(
                "it speaks protocol version {v}, this host version {PROTOCOL_VERSION}: update the rig's firmware or this host (docs/rig-protocol.md)"
            ));
        }
        let r = self.guard.rejected;
        if r.unsigned > 0 {
            notes.push(format!("{} unsigned frames arrived, and this host takes signed ones only: is the rig running --unsigned?", r.unsigned));
        }
        if r.unauthenticated > 0 {
            notes.push(format!("{} frames did not authenticate: a different key on the rig (compare fingerprints), or an impostor", r.unauthenticated));
        }
        notes.join("; ")
    }

    /// Waits up to `timeout` for the first valid frame that `want` accepts.
    pub fn wait_for(&mut self, timeout: Duration, want: impl Fn(&Frame) -> bool) -> io::Result<Option<Frame>> {
        let end = self.clock.now() + timeout;
        let mut frames = Vec::new();
        loop {
            frames.clear();
            self.poll(&mut frames)?;
            if let Some(f) = frames.into_iter().find(|f| want(f)) {
                return Ok(Some(f));
            }
            frames = Vec::new();
            if self.clock.now() >= end {
                return Ok(None);
            }
            self.clock.sleep(Duration::from_micros(200));
        }
    }
}
