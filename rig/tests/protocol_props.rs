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
