//! The frames of the wire protocol between the host and the rig's I/O
//! bridge: their layout, encoding and decoding (what a frame *means* to each
//! side is in [`crate::link::protocol`]).
//!
//! One frame layout for every transport (UDP datagram or serial byte
//! stream), documented byte by byte in `docs/rig-protocol.md`:
//!
//! ```text
//! A5 5A | version u8 | type u8 | payload_len u16 | seq u32 | time_us u64 | payload
//!       | flags u8 | link_id u8 | timestamp u48 | mac [u8; 6] | crc u16
//! ```
//!
//! All integers are little-endian. The seal (flags to mac) is MAVLink 2's
//! signature: a link id, a 48-bit timestamp that must grow with every
//! frame, and a truncated HMAC-SHA256 over everything from the version to
//! the timestamp (see [`crate::link::key`]; what a side accepts is
//! [`crate::link::guard`]'s business). The CRC is CRC-16/CCITT-FALSE over
//! everything after the two sync bytes up to the CRC. Every message type has
//! a fixed payload length, so a corrupted type or length byte is rejected
//! before the CRC is even looked at, and every single-bit error is caught.
//!
//! Nothing here panics on any input: [`decode_frame`] returns a [`DecodeError`],
//! and the streaming [`Decoder`] skips garbage and resynchronizes on the next
//! sync pattern.

use std::fmt;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};

use crate::link::key::{Key, MAC_LEN};

/// The two bytes that start every frame.
pub const SYNC: [u8; 2] = [0xA5, 0x5A];
/// Protocol version carried in every frame (2: frames carry the seal).
pub const PROTOCOL_VERSION: u8 = 2;
/// Sync, version, type, length, sequence number, timestamp.
pub const HEADER_LEN: usize = 18;
pub const CRC_LEN: usize = 2;
/// The longest payload of any message type (the sensor frame).
pub const MAX_PAYLOAD: usize = 24;
/// Flags, link id, 48-bit timestamp, truncated MAC.
pub const SEAL_LEN: usize = 1 + 1 + 6 + MAC_LEN;
pub const MAX_FRAME: usize = HEADER_LEN + MAX_PAYLOAD + SEAL_LEN + CRC_LEN;
/// The seal's flag: the MAC is set (a frame without it is unsigned).
pub const FLAG_SIGNED: u8 = 1;
/// The largest seal timestamp (48 bits).
pub const TIMESTAMP_MAX: u64 = (1 << 48) - 1;

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xor-out).
const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// CRC of a frame's protected bytes (everything between sync and CRC).
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC16.checksum(bytes)
}

/// Message type byte.
pub mod msg_type {
    pub const SENSOR: u8 = 0x01;
    pub const COMMAND: u8 = 0x02;
    pub const HEARTBEAT: u8 = 0x03;
    pub const FAULT: u8 = 0x04;
    pub const REFUSAL: u8 = 0x05;
}

/// Status flag bits of a sensor frame.
pub mod status {
    /// The rig drives the motor (the host's last command had `enable` set).
    pub const ENABLED: u16 = 1 << 0;
    /// The rig-side watchdog fired: no command for 3 periods, output zeroed.
    pub const WATCHDOG: u16 = 1 << 1;
    /// The +-0.5 m soft-limit switch cuts the motor.
    pub const SOFT_LIMIT: u16 = 1 << 2;
    /// The cart touches a rail end.
    pub const RAIL_END: u16 = 1 << 3;
    /// A fault code is latched (see the frame's `fault`).
    pub const FAULT: u16 = 1 << 4;
    /// The frame comes from the virtual rig (simulator), not hardware.
    pub const SIMULATED: u16 = 1 << 15;
}

/// Why the rig (or the host) stopped driving the motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FaultCode {
    None,
    /// No command for 3 periods.
    Watchdog,
    SoftLimit,
    RailEnd,
    /// Encoder or ADC reading impossible (disconnected sensor, railed ADC).
    Sensor,
    Amplifier,
    /// A frame that failed its CRC or layout check was received.
    BadFrame,
    EmergencyStop,
    /// A code this version does not know; kept so that nothing is lost.
    Other(u8),
}

impl FaultCode {
    pub fn to_u8(self) -> u8 {
        match self {
            FaultCode::None => 0,
            FaultCode::Watchdog => 1,
            FaultCode::SoftLimit => 2,
            FaultCode::RailEnd => 3,
            FaultCode::Sensor => 4,
            FaultCode::Amplifier => 5,
            FaultCode::BadFrame => 6,
            FaultCode::EmergencyStop => 7,
            FaultCode::Other(c) => c,
        }
    }

    pub fn from_u8(c: u8) -> Self {
        match c {
            0 => FaultCode::None,
            1 => FaultCode::Watchdog,
            2 => FaultCode::SoftLimit,
            3 => FaultCode::RailEnd,
            4 => FaultCode::Sensor,
            5 => FaultCode::Amplifier,
            6 => FaultCode::BadFrame,
            7 => FaultCode::EmergencyStop,
            c => FaultCode::Other(c),
        }
    }
}

/// Rig to host, once per period: the raw readings of one sample tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SensorFrame {
    /// Quadrature encoder count (zero wherever the rig powered up).
    pub encoder_counts: i32,
    /// Potentiometer voltage as a signed ADC code.
    pub adc_angle_code: i32,
    /// The amplifier's monitor output over the period that just ended, in
    /// set-point codes (0 while the soft limit or the watchdog cuts it).
    pub amp_readback_code: i32,
    /// The set-point latched at this tick, held until the next one.
    pub latched_set_point_code: i32,
    /// Sequence number of the command frame latched at this tick (0: none).
    pub command_seq: u32,
    /// [`status`] bits.
    pub status: u16,
    pub fault: FaultCode,
}

impl SensorFrame {
    /// The frame a host holds before the rig's first one arrives: all zero,
    /// no fault (a reading of the wire's own type, so it lives beside it).
    pub const NONE: SensorFrame = SensorFrame {
        encoder_counts: 0,
        adc_angle_code: 0,
        amp_readback_code: 0,
        latched_set_point_code: 0,
        command_seq: 0,
        status: 0,
        fault: FaultCode::None,
    };
}

/// Host to rig, once per period: the set-point to latch at the next tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandFrame {
    /// Amplifier set-point in codes (scale in the rig's configuration).
    pub set_point_code: i32,
    /// Drive the motor; with `false` the rig outputs zero.
    pub enable: bool,
    /// Sequence number of the sensor frame this command answers.
    pub sensor_seq: u32,
}

/// A fault report, sent by whichever side detects one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FaultReport {
    pub code: FaultCode,
    /// Code-specific detail (e.g. the offending count).
    pub detail: i32,
}

/// Why a rig refuses a host's frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefusalReason {
    /// Another host holds the session (the refusal names it).
    SessionHeld,
    /// The frame's MAC does not verify: another key, or forged.
    Unauthenticated,
    /// An unsigned frame to a rig that was not started unsigned.
    UnsignedRefused,
    /// A timestamp not above the newest the rig accepted: a replay, or a
    /// host whose clock is behind the last host's.
    Stale,
    /// A code this version does not know.
    Other(u8),
}

impl RefusalReason {
    fn to_u8(self) -> u8 {
        match self {
            RefusalReason::SessionHeld => 1,
            RefusalReason::Unauthenticated => 2,
            RefusalReason::UnsignedRefused => 3,
            RefusalReason::Stale => 4,
            RefusalReason::Other(c) => c,
        }
    }

    fn from_u8(c: u8) -> Self {
        match c {
            1 => RefusalReason::SessionHeld,
            2 => RefusalReason::Unauthenticated,
            3 => RefusalReason::UnsignedRefused,
            4 => RefusalReason::Stale,
            c => RefusalReason::Other(c),
        }
    }
}

/// Rig to a host it does not serve: why, and who holds the session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Refusal {
    pub reason: RefusalReason,
    /// The session holder's address (`None`: none, or not an IP link).
    pub holder: Option<SocketAddr>,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let holder = self.holder.map_or_else(|| "another host".to_string(), |h| format!("the host at udp://{h}"));
        match self.reason {
            RefusalReason::SessionHeld => write!(f, "the rig is in a session with {holder}; it obeys no other host until that session ends"),
            RefusalReason::Unauthenticated => {
                write!(f, "the rig could not authenticate this host's frames: the two sides hold different keys (compare the key fingerprints both print)")
            }
            RefusalReason::UnsignedRefused => write!(
                f,
                "the rig takes signed frames only (it was not started with --unsigned): give this host the rig's key (--key) instead of --unsigned"
            ),
            RefusalReason::Stale => write!(
                f,
                "the rig has accepted newer frame timestamps than this host's: a replay, or this host's clock is behind the last host's (timestamps are wall-clock time)"
            ),
            RefusalReason::Other(c) => write!(f, "the rig refused this host (reason code {c})"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    Sensor(SensorFrame),
    Command(CommandFrame),
    /// Keeps a link alive and tells a UDP rig where the host is.
    Heartbeat,
    Fault(FaultReport),
    /// The rig refuses a host (sent to that host only).
    Refusal(Refusal),
}

impl Message {
    fn type_byte(&self) -> u8 {
        match self {
            Message::Sensor(_) => msg_type::SENSOR,
            Message::Command(_) => msg_type::COMMAND,
            Message::Heartbeat => msg_type::HEARTBEAT,
            Message::Fault(_) => msg_type::FAULT,
            Message::Refusal(_) => msg_type::REFUSAL,
        }
    }
}

/// Payload length of each message type; `None` for an unknown type.
pub fn payload_len(type_byte: u8) -> Option<usize> {
    match type_byte {
        msg_type::SENSOR => Some(24),
        msg_type::COMMAND => Some(12),
        msg_type::HEARTBEAT => Some(0),
        msg_type::FAULT => Some(8),
        msg_type::REFUSAL => Some(20),
        _ => None,
    }
}

/// One message with its sequence number and the sender's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame {
    /// Per-sender counter, +1 per frame sent, wrapping.
    pub seq: u32,
    /// Sender's monotonic clock, microseconds since it started.
    pub time_us: u64,
    pub msg: Message,
}

/// A frame's seal: who sent it on which link, and when (its MAC is
/// checked on decoding, against the receiver's key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Seal {
    /// The MAC is set ([`FLAG_SIGNED`]).
    pub signed: bool,
    /// The sender's link (MAVLink's link id): a host picks one per session.
    pub link_id: u8,
    /// 48 bits, in 10 us units; each frame's is above the last one's.
    pub timestamp: u64,
}

/// A frame as received: with its seal, and whether its MAC verified
/// under the receiver's key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Received {
    pub frame: Frame,
    pub seal: Seal,
    pub authentic: bool,
}

/// An encoded frame, on the stack.
#[derive(Clone, Copy)]
pub struct FrameBytes {
    buf: [u8; MAX_FRAME],
    len: usize,
}

impl FrameBytes {
    pub fn as_slice(&self) -> &[u8] {
        &self.buf[..self.len]
    }
}

impl std::ops::Deref for FrameBytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        self.as_slice()
    }
}

/// Encodes a frame, unsigned, with a zero seal.
pub fn encode_frame(frame: &Frame) -> FrameBytes {
    encode_sealed(frame, Seal::default(), None)
}

/// Encodes a frame with `seal`; signs it when given a key.
pub fn encode_sealed(frame: &Frame, seal: Seal, key: Option<&Key>) -> FrameBytes {
    let mut b = [0u8; MAX_FRAME];
    let t = frame.msg.type_byte();
    let n = payload_len(t).unwrap_or(0);
    b[0..2].copy_from_slice(&SYNC);
    b[2] = PROTOCOL_VERSION;
    b[3] = t;
    b[4..6].copy_from_slice(&(n as u16).to_le_bytes());
    b[6..10].copy_from_slice(&frame.seq.to_le_bytes());
    b[10..18].copy_from_slice(&frame.time_us.to_le_bytes());
    let p = &mut b[HEADER_LEN..HEADER_LEN + n];
    match frame.msg {
        Message::Sensor(s) => {
            p[0..4].copy_from_slice(&s.encoder_counts.to_le_bytes());
            p[4..8].copy_from_slice(&s.adc_angle_code.to_le_bytes());
            p[8..12].copy_from_slice(&s.amp_readback_code.to_le_bytes());
            p[12..16].copy_from_slice(&s.latched_set_point_code.to_le_bytes());
            p[16..20].copy_from_slice(&s.command_seq.to_le_bytes());
            p[20..22].copy_from_slice(&s.status.to_le_bytes());
            p[22] = s.fault.to_u8();
            p[23] = 0;
        }
        Message::Command(c) => {
            p[0..4].copy_from_slice(&c.set_point_code.to_le_bytes());
            p[4] = c.enable as u8;
            p[5..8].copy_from_slice(&[0, 0, 0]);
            p[8..12].copy_from_slice(&c.sensor_seq.to_le_bytes());
        }
        Message::Heartbeat => {}
        Message::Fault(f) => {
            p[0] = f.code.to_u8();
            p[1..4].copy_from_slice(&[0, 0, 0]);
            p[4..8].copy_from_slice(&f.detail.to_le_bytes());
        }
        Message::Refusal(r) => encode_refusal(p, &r),
    }
    let s = HEADER_LEN + n;
    b[s] = if key.is_some() { FLAG_SIGNED } else { 0 };
    b[s + 1] = seal.link_id;
    b[s + 2..s + 8].copy_from_slice(&(seal.timestamp & TIMESTAMP_MAX).to_le_bytes()[..6]);
    if let Some(k) = key {
        let mac = k.sign(&b[2..s + 8]);
        b[s + 8..s + 8 + MAC_LEN].copy_from_slice(&mac);
    }
    let end = s + SEAL_LEN;
    let crc = crc16(&b[2..end]);
    b[end..end + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
    FrameBytes { buf: b, len: end + CRC_LEN }
}

/// Why bytes are not a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// Fewer bytes than the frame needs (so far).
    Incomplete { needed: usize, got: usize },
    BadSync,
    BadVersion(u8),
    UnknownType(u8),
    /// The length field does not match the type's fixed payload length.
    BadLength { type_byte: u8, len: u16 },
    BadCrc { computed: u16, received: u16 },
    /// A reserved byte or flag that must be zero is not.
    BadPayload,
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Incomplete { needed, got } => write!(f, "incomplete frame: {got} of {needed} bytes"),
            DecodeError::BadSync => write!(f, "no sync pattern A5 5A"),
            DecodeError::BadVersion(v) => write!(f, "protocol version {v}, expected {PROTOCOL_VERSION}"),
            DecodeError::UnknownType(t) => write!(f, "unknown message type 0x{t:02x}"),
            DecodeError::BadLength { type_byte, len } => {
                write!(f, "payload length {len} does not match message type 0x{type_byte:02x}")
            }
            DecodeError::BadCrc { computed, received } => {
                write!(f, "CRC mismatch: computed 0x{computed:04x}, received 0x{received:04x}")
            }
            DecodeError::BadPayload => write!(f, "reserved payload bits set"),
        }
    }
}

impl std::error::Error for DecodeError {}

fn i32_at(p: &[u8], i: usize) -> i32 {
    i32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]])
}

fn u32_at(p: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]])
}

/// The total length of the frame whose header starts `bytes`, after checking
/// sync, version, type and length; `Incomplete` if the header is not all there.
fn checked_len(bytes: &[u8]) -> Result<usize, DecodeError> {
    let got = bytes.len();
    if got >= 1 && bytes[0] != SYNC[0] || got >= 2 && bytes[1] != SYNC[1] {
        return Err(DecodeError::BadSync);
    }
    if got >= 3 && bytes[2] != PROTOCOL_VERSION {
        return Err(DecodeError::BadVersion(bytes[2]));
    }
    if got < 6 {
        return Err(DecodeError::Incomplete { needed: HEADER_LEN + CRC_LEN, got });
    }
    let t = bytes[3];
    let len = u16::from_le_bytes([bytes[4], bytes[5]]);
    let expected = payload_len(t).ok_or(DecodeError::UnknownType(t))?;
    if len as usize != expected {
        return Err(DecodeError::BadLength { type_byte: t, len });
    }
    Ok(HEADER_LEN + expected + SEAL_LEN + CRC_LEN)
}

fn encode_refusal(p: &mut [u8], r: &Refusal) {
    p[0] = r.reason.to_u8();
    match r.holder {
        None => {}
        Some(SocketAddr::V4(a)) => {
            p[1] = 4;
            p[2..4].copy_from_slice(&a.port().to_le_bytes());
            p[4..8].copy_from_slice(&a.ip().octets());
        }
        Some(SocketAddr::V6(a)) => {
            p[1] = 6;
            p[2..4].copy_from_slice(&a.port().to_le_bytes());
            p[4..20].copy_from_slice(&a.ip().octets());
        }
    }
}

fn decode_refusal(p: &[u8]) -> Result<Message, DecodeError> {
    let port = u16::from_le_bytes([p[2], p[3]]);
    let holder = match p[1] {
        0 => None,
        4 => Some(SocketAddr::new(IpAddr::V4(Ipv4Addr::new(p[4], p[5], p[6], p[7])), port)),
        6 => {
            let o: [u8; 16] = p[4..20].try_into().map_err(|_| DecodeError::BadPayload)?;
            Some(SocketAddr::new(IpAddr::V6(Ipv6Addr::from(o)), port))
        }
        _ => return Err(DecodeError::BadPayload),
    };
    Ok(Message::Refusal(Refusal { reason: RefusalReason::from_u8(p[0]), holder }))
}

/// Decodes the frame at the start of `bytes`; returns it and its length
/// (its seal unread: [`decode_sealed`] reads and checks it).
pub fn decode_frame(bytes: &[u8]) -> Result<(Frame, usize), DecodeError> {
    decode_sealed(bytes, None).map(|(r, n)| (r.frame, n))
}

/// Decodes the frame at the start of `bytes` with its seal; its MAC is
/// checked against `key` (`authentic` is false without one).
pub fn decode_sealed(bytes: &[u8], key: Option<&Key>) -> Result<(Received, usize), DecodeError> {
    let total = checked_len(bytes)?;
    if bytes.len() < total {
        return Err(DecodeError::Incomplete { needed: total, got: bytes.len() });
    }
    let end = total - CRC_LEN;
    let computed = crc16(&bytes[2..end]);
    let received = u16::from_le_bytes([bytes[end], bytes[end + 1]]);
    if computed != received {
        return Err(DecodeError::BadCrc { computed, received });
    }
    let seq = u32_at(bytes, 6);
    let time_us = u64::from_le_bytes(bytes[10..18].try_into().unwrap_or([0; 8]));
    let s = end - SEAL_LEN;
    let seal = read_seal(&bytes[s..end])?;
    let mac = &bytes[s + 8..end];
    let authentic = seal.signed && key.is_some_and(|k| k.verify(&bytes[2..s + 8], mac));
    let msg = decode_payload(bytes[3], &bytes[HEADER_LEN..s])?;
    Ok((Received { frame: Frame { seq, time_us, msg }, seal, authentic }, total))
}

/// The seal's fields (an unsigned frame's MAC must be zero).
fn read_seal(b: &[u8]) -> Result<Seal, DecodeError> {
    let flags = b[0];
    if flags & !FLAG_SIGNED != 0 || (flags & FLAG_SIGNED == 0 && b[8..].iter().any(|&x| x != 0)) {
        return Err(DecodeError::BadPayload);
    }
    let mut t = [0u8; 8];
    t[..6].copy_from_slice(&b[2..8]);
    Ok(Seal { signed: flags & FLAG_SIGNED != 0, link_id: b[1], timestamp: u64::from_le_bytes(t) })
}

/// A payload of type `t` (its length already checked).
fn decode_payload(t: u8, p: &[u8]) -> Result<Message, DecodeError> {
    let msg = match t {
        msg_type::SENSOR => {
            if p[23] != 0 {
                return Err(DecodeError::BadPayload);
            }
            Message::Sensor(SensorFrame {
                encoder_counts: i32_at(p, 0),
                adc_angle_code: i32_at(p, 4),
                amp_readback_code: i32_at(p, 8),
                latched_set_point_code: i32_at(p, 12),
                command_seq: u32_at(p, 16),
                status: u16::from_le_bytes([p[20], p[21]]),
                fault: FaultCode::from_u8(p[22]),
            })
        }
        msg_type::COMMAND => {
            if p[4] > 1 || p[5..8] != [0, 0, 0] {
                return Err(DecodeError::BadPayload);
            }
            Message::Command(CommandFrame { set_point_code: i32_at(p, 0), enable: p[4] == 1, sensor_seq: u32_at(p, 8) })
        }
        msg_type::HEARTBEAT => Message::Heartbeat,
        msg_type::FAULT => {
            if p[1..4] != [0, 0, 0] {
                return Err(DecodeError::BadPayload);
            }
            Message::Fault(FaultReport { code: FaultCode::from_u8(p[0]), detail: i32_at(p, 4) })
        }
        msg_type::REFUSAL => decode_refusal(p)?,
        t => return Err(DecodeError::UnknownType(t)),
    };
    Ok(msg)
}

/// Turns a byte stream (serial) or a run of datagrams (UDP) into frames,
/// skipping whatever is not a valid frame.
///
/// The buffer is bounded: bytes that can never start a frame are dropped at
/// once, so a flood of garbage cannot grow it.
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    /// Frames that had a sync pattern but failed a check.
    pub bad_frames: u64,
    /// Bytes dropped while looking for a sync pattern.
    pub skipped_bytes: u64,
    /// The version of the last frame of another protocol version seen
    /// (what a host or rig of that version is told).
    pub other_version: Option<u8>,
    /// The key MACs are checked with.
    key: Option<Key>,
}

impl Decoder {
    pub fn new() -> Self {
        Decoder::with_key(None)
    }

    /// A decoder that checks each frame's MAC against `key`.
    pub fn with_key(key: Option<Key>) -> Self {
        Decoder { buf: Vec::with_capacity(4 * MAX_FRAME), bad_frames: 0, skipped_bytes: 0, other_version: None, key }
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Drops everything buffered.
    pub fn clear(&mut self) {
        self.skipped_bytes += self.buf.len() as u64;
        self.buf.clear();
    }

    /// One datagram: its frame if it is exactly one valid frame, else
    /// nothing, the datagram dropped whole and counted as one bad frame
    /// (docs/rig-protocol.md: two frames in one datagram, a frame with
    /// bytes before or after it, or a truncated one, is no frame; a stream
    /// decoder would take the frames out of it).
    pub fn datagram(&mut self, bytes: &[u8]) -> Option<Received> {
        match decode_sealed(bytes, self.key.as_ref()) {
            Ok((r, n)) if n == bytes.len() => return Some(r),
            Ok(_) => {}
            Err(DecodeError::BadVersion(v)) => self.other_version = Some(v),
            Err(_) => {}
        }
        self.bad_frames += 1;
        self.skipped_bytes += bytes.len() as u64;
        None
    }

    /// Bytes waiting for the rest of a frame.
    pub fn buffered(&self) -> usize {
        self.buf.len()
    }

    /// The next complete valid frame, or `None` until more bytes arrive.
    pub fn next_frame(&mut self) -> Option<Frame> {
        self.next_received().map(|r| r.frame)
    }

    /// The next complete valid frame with its seal, or `None` until more bytes arrive.
    pub fn next_received(&mut self) -> Option<Received> {
        loop {
            // Align the buffer on a sync pattern (or a lone first sync byte at the end).
            let start = self.buf.windows(2).position(|w| w == SYNC).unwrap_or_else(|| {
                if self.buf.last() == Some(&SYNC[0]) {
                    self.buf.len() - 1
                } else {
                    self.buf.len()
                }
            });
            if start > 0 {
                self.skipped_bytes += start as u64;
                self.buf.drain(..start);
            }
            match decode_sealed(&self.buf, self.key.as_ref()) {
                Ok((r, n)) => {
                    self.buf.drain(..n);
                    return Some(r);
                }
                Err(DecodeError::Incomplete { .. }) => return None,
                Err(e) => {
                    if let DecodeError::BadVersion(v) = e {
                        self.other_version = Some(v);
                    }
                    // Not a frame after all: step past this sync and look again.
                    self.bad_frames += 1;
                    self.skipped_bytes += 1;
                    self.buf.drain(..1);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor() -> Frame {
        Frame {
            seq: 7,
            time_us: 123_456,
            msg: Message::Sensor(SensorFrame {
                encoder_counts: -1234,
                adc_angle_code: 2086,
                amp_readback_code: -300,
                latched_set_point_code: 99,
                command_seq: 6,
                status: status::ENABLED | status::SIMULATED,
                fault: FaultCode::None,
            }),
        }
    }

    #[test]
    fn sensor_frame_layout_matches_the_document() {
        let b = encode_frame(&sensor());
        assert_eq!(b.len(), 58);
        assert_eq!(&b[0..6], &[0xA5, 0x5A, 2, 1, 24, 0]);
        assert_eq!(&b[6..10], &7u32.to_le_bytes());
        assert_eq!(&b[18..22], &(-1234i32).to_le_bytes());
        // CRC-16/CCITT-FALSE check value of "123456789" is 0x29B1.
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn stream_decoder_resyncs_after_garbage_and_a_damaged_frame() {
        let f = sensor();
        let good = encode_frame(&f);
        let mut bad = good.as_slice().to_vec();
        bad[20] ^= 0x10;
        let mut d = Decoder::new();
        d.push(&[0x00, 0xA5, 0x11, 0xA5]);
        d.push(&bad);
        d.push(&good[..10]);
        assert_eq!(d.next_frame(), None);
        d.push(&good[10..]);
        assert_eq!(d.next_frame(), Some(f));
        assert_eq!(d.next_frame(), None);
        assert_eq!(d.bad_frames, 1);
    }
}

#[cfg(test)]
mod seal_tests {
    use super::*;

    fn heartbeat() -> Frame {
        Frame { seq: 1, time_us: 5, msg: Message::Heartbeat }
    }

    #[test]
    fn a_signed_frame_verifies_under_its_key_only() {
        let k = Key::from_bytes([3; 32]);
        let seal = Seal { signed: true, link_id: 9, timestamp: TIMESTAMP_MAX };
        let b = encode_sealed(&heartbeat(), seal, Some(&k));
        let (r, n) = decode_sealed(&b, Some(&k)).unwrap();
        assert_eq!((r.seal, r.authentic, n), (seal, true, b.len()));
        assert!(!decode_sealed(&b, Some(&Key::from_bytes([4; 32]))).unwrap().0.authentic);
        // Unsigned: never authentic, whatever the key.
        let u = encode_sealed(&heartbeat(), Seal { signed: false, ..seal }, None);
        assert!(!decode_sealed(&u, Some(&k)).unwrap().0.authentic);
    }

    #[test]
    fn a_refusal_names_the_holder() {
        let holder: SocketAddr = "127.0.0.1:4567".parse().unwrap();
        let f = Frame { seq: 2, time_us: 0, msg: Message::Refusal(Refusal { reason: RefusalReason::SessionHeld, holder: Some(holder) }) };
        let (g, _) = decode_frame(&encode_frame(&f)).unwrap();
        assert_eq!(g, f);
        let Message::Refusal(r) = g.msg else { unreachable!() };
        assert!(r.to_string().contains("udp://127.0.0.1:4567"), "{r}");
    }

    #[test]
    fn a_frame_of_another_version_is_told_apart() {
        let mut b = encode_frame(&heartbeat()).as_slice().to_vec();
        b[2] = 1;
        let mut d = Decoder::new();
        d.push(&b);
        assert_eq!(d.next_frame(), None);
        assert_eq!(d.other_version, Some(1));
    }
}
