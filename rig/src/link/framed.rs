//! A framed link: a [`Transport`], the frame [`Decoder`] and the clock of
//! the side that holds it. Frames in, frames out, and the time they are
//! stamped and waited with: what the host loop, the start-up and the
//! virtual rig each hold, whichever transport is underneath.

use std::io;
use std::sync::Arc;
use std::time::Duration;

use crate::link::clock::{Clock, RealClock};
use crate::link::frames::{encode_frame, Decoder, Frame, Message};
use crate::link::transport::Transport;

/// Transport plus decoder plus the clock of the side that holds it:
/// frames in, frames out, and the time they are stamped and waited with.
pub struct Link {
    pub transport: Box<dyn Transport>,
    pub decoder: Decoder,
    seq: u32,
    clock: Arc<dyn Clock>,
    buf: [u8; 2048],
}

impl Link {
    /// A link on this machine's real clock (starting now).
    pub fn new(transport: Box<dyn Transport>) -> Self {
        Link::with_clock(transport, RealClock::new())
    }

    /// A link on `clock` (a simulated one, for the simulated link).
    pub fn with_clock(transport: Box<dyn Transport>, clock: Arc<dyn Clock>) -> Self {
        Link { transport, decoder: Decoder::new(), seq: 0, clock, buf: [0; 2048] }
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
        self.transport.send(&encode_frame(&f))?;
        Ok(self.seq)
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
            if self.transport.is_datagram() {
                self.decoder.clear();
            }
            self.decoder.push(&self.buf[..n]);
            while let Some(f) = self.decoder.next_frame() {
                out.push(f);
            }
        }
        Ok(())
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
