//! The decoder never panics, and every frame survives a round trip; damaged
//! frames are rejected, never mistaken for valid ones.

use proptest::prelude::*;
use rig::*;

fn fault() -> impl Strategy<Value = FaultCode> {
    any::<u8>().prop_map(FaultCode::from_u8)
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<i32>(), any::<i32>(), any::<i32>(), any::<i32>(), any::<u32>(), any::<u16>(), fault()).prop_map(
            |(e, a, r, l, c, s, f)| Message::Sensor(SensorFrame {
                encoder_counts: e,
                adc_angle_code: a,
                amp_readback_code: r,
                latched_set_point_code: l,
                command_seq: c,
                status: s,
                fault: f,
            })
        ),
        (any::<i32>(), any::<bool>(), any::<u32>())
            .prop_map(|(c, e, s)| Message::Command(CommandFrame { set_point_code: c, enable: e, sensor_seq: s })),
        Just(Message::Heartbeat),
        (fault(), any::<i32>()).prop_map(|(code, detail)| Message::Fault(FaultReport { code, detail })),
    ]
}

fn frame() -> impl Strategy<Value = Frame> {
    (any::<u32>(), any::<u64>(), message()).prop_map(|(seq, time_us, msg)| Frame { seq, time_us, msg })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn round_trip(f in frame()) {
        let b = encode_frame(&f);
        let (g, n) = decode_frame(&b).expect("a frame just encoded decodes");
        prop_assert_eq!(g, f);
        prop_assert_eq!(n, b.len());
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..200)) {
        let _ = decode_frame(&bytes);
        let mut d = Decoder::new();
        d.push(&bytes);
        while d.next_frame().is_some() {}
        prop_assert!(d.buffered() <= bytes.len());
    }

    #[test]
    fn bytes_starting_with_sync_never_panic(tail in proptest::collection::vec(any::<u8>(), 0..60), t in any::<u8>(), len in 0u16..40) {
        let mut b = vec![0xA5, 0x5A, PROTOCOL_VERSION, t];
        b.extend_from_slice(&len.to_le_bytes());
        b.extend_from_slice(&tail);
        let _ = decode_frame(&b);
        let mut d = Decoder::new();
        d.push(&b);
        while d.next_frame().is_some() {}
    }

    #[test]
    fn truncated_frames_are_incomplete(f in frame(), cut in 0usize..MAX_FRAME) {
        let b = encode_frame(&f);
        let cut = cut % b.len();
        let r = decode_frame(&b[..cut]);
        prop_assert!(matches!(r, Err(DecodeError::Incomplete { .. })), "{:?}", r);
        let mut d = Decoder::new();
        d.push(&b[..cut]);
        prop_assert_eq!(d.next_frame(), None);
        // The rest arrives: the frame comes out whole.
        d.push(&b[cut..]);
        prop_assert_eq!(d.next_frame(), Some(f));
    }

    #[test]
    fn every_single_bit_flip_is_rejected(f in frame(), bit in 0usize..(MAX_FRAME * 8)) {
        let mut b = encode_frame(&f).as_slice().to_vec();
        let bit = bit % (b.len() * 8);
        b[bit / 8] ^= 1 << (bit % 8);
        let r = decode_frame(&b);
        prop_assert!(r.is_err(), "flipped bit {} accepted: {:?}", bit, r);
    }

    #[test]
    fn stream_recovers_every_good_frame_among_damaged_ones(
        frames in proptest::collection::vec((frame(), any::<bool>(), any::<u16>()), 1..20),
        garbage in proptest::collection::vec(any::<u8>(), 0..30),
        chunk in 1usize..50,
    ) {
        let mut stream = garbage.clone();
        let mut good = Vec::new();
        for (f, damage, where_) in &frames {
            let mut b = encode_frame(f).as_slice().to_vec();
            if *damage {
                // Damage past the sync so that the frame is seen and rejected.
                let i = 2 + (*where_ as usize) % (b.len() - 2);
                b[i] ^= 0x01;
            } else {
                good.push(*f);
            }
            stream.extend_from_slice(&b);
        }
        let mut d = Decoder::new();
        let mut out = Vec::new();
        for c in stream.chunks(chunk) {
            d.push(c);
            while let Some(f) = d.next_frame() {
                out.push(f);
            }
        }
        // Random garbage cannot form a valid frame (sync, version, type, length and CRC).
        prop_assert_eq!(out, good);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// docs/rig-protocol.md: "A datagram that is not exactly one valid frame
    /// is dropped whole." Two frames, or one with bytes before or after it,
    /// are no frame (a stream decoder takes the frames out of them).
    #[test]
    fn a_datagram_is_exactly_one_frame_or_none(f in frame(), g in frame(), extra in proptest::collection::vec(any::<u8>(), 1..8)) {
        let (a, b) = (encode_frame(&f).as_slice().to_vec(), encode_frame(&g).as_slice().to_vec());
        let mut d = Decoder::new();
        prop_assert_eq!(d.datagram(&a).map(|r| r.frame), Some(f));
        let two = [a.clone(), b.clone()].concat();
        let after = [a.clone(), extra.clone()].concat();
        let before = [extra.clone(), a.clone()].concat();
        for (what, bytes) in [("two frames", &two), ("bytes after", &after), ("bytes before", &before), ("truncated", &a[..a.len() - 1].to_vec())] {
            let bad = d.bad_frames;
            prop_assert!(d.datagram(bytes).is_none(), "{} decoded", what);
            prop_assert_eq!(d.bad_frames, bad + 1, "{} counted as one bad frame", what);
        }
    }
}

/// Datagrams handed over one per read, or the same bytes as a byte stream.
struct Datagrams {
    queue: std::collections::VecDeque<Vec<u8>>,
    datagram: bool,
}

impl Transport for Datagrams {
    fn send(&mut self, _bytes: &[u8]) -> std::io::Result<()> {
        Ok(())
    }
    fn try_recv(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        Ok(self.queue.pop_front().map_or(0, |d| {
            buf[..d.len()].copy_from_slice(&d);
            d.len()
        }))
    }
    fn is_datagram(&self) -> bool {
        self.datagram
    }
    fn describe(&self) -> String {
        "test datagrams".into()
    }
}

#[test]
fn a_link_drops_a_datagram_carrying_two_frames_and_a_stream_keeps_both() {
    let frame = |seq| Frame { seq, time_us: 5000 * seq as u64, msg: Message::Heartbeat };
    let (a, b, c) = (encode_frame(&frame(1)).as_slice().to_vec(), encode_frame(&frame(2)).as_slice().to_vec(), encode_frame(&frame(3)).as_slice().to_vec());
    let poll = |datagram: bool| {
        let queue = [[a.clone(), b.clone()].concat(), c.clone()].into_iter().collect();
        let mut link = Link::new(Box::new(Datagrams { queue, datagram }));
        let mut out = Vec::new();
        link.poll(&mut out).unwrap();
        (out.iter().map(|f| f.seq).collect::<Vec<_>>(), link.decoder.bad_frames)
    };
    // UDP: the two-frame datagram is dropped whole, the next one is read.
    assert_eq!(poll(true), (vec![3], 1));
    // Serial: frames back to back in the stream, all three read.
    assert_eq!(poll(false), (vec![1, 2, 3], 0));
}
