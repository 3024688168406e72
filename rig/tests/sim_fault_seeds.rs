//! The simulated rig's frame loss follows `--seed` (issue 36, item 9): its
//! dice were seeded with `faults.seed ^ seed`, both the same value on the
//! first episode, so every seed lost the same frames.

mod common;

use std::collections::BTreeSet;
use std::sync::atomic::AtomicBool;

use common::*;
use rig::flags;

/// The sensor frames (by sequence number) that never reached the host in
/// 1 s of balancing with 10 % of the rig's frames lost.
fn lost_frames(seed: u64) -> BTreeSet<u32> {
    let spec: rig::SimSpec = format!("loss=0.1&seed={seed}").parse().unwrap();
    let mut policy = lqr();
    let o = run_sim(&spec, policy.as_mut(), &tolerant(1.0), &AtomicBool::new(false));
    let seen: BTreeSet<u32> = o.log.records.iter().filter(|r| r.has(flags::FRESH)).map(|r| r.sensor_seq).collect();
    let last = *seen.iter().next_back().expect("frames arrived");
    (1..last).filter(|s| !seen.contains(s)).collect()
}

#[test]
fn each_seed_loses_its_own_frames_and_a_seed_replays_its_own() {
    let lost: Vec<BTreeSet<u32>> = [1, 2, 3].map(lost_frames).into();
    for (i, l) in lost.iter().enumerate() {
        // About 20 of 200 frames; the same seed loses the same ones.
        assert!((5..=50).contains(&l.len()), "seed {}: {} frames lost", i + 1, l.len());
    }
    assert_eq!(lost[0], lost_frames(1), "seed 1 run twice");
    assert!(lost[0] != lost[1] && lost[1] != lost[2] && lost[0] != lost[2], "seeds 1-3 lost the same frames: {lost:?}");
}
