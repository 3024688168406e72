//! The authenticated session (issue 34, part 1), in virtual time on the
//! simulated link: the rig obeys and serves only the host that opened the
//! session (its address and the key), refuses replays, tells a second host
//! who holds the session, refuses an unsigned host unless started
//! unsigned; the key file's rules. Each test is one defect of the probe
//! that found the virtual rig serving and obeying any local sender.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::sync::atomic::AtomicBool;

use common::*;
use rig::{decode_frame, Attack, AttackKind, HostConfig, Key, Message, RefusalReason, Security, SimSpec, StopReason};
use rig::{ATTACKER_ADDR, FORGED_SEQ, HOST_ADDR, SECOND_HOST_ADDR};

fn attacked(kinds: &[AttackKind], from_s: f64, until_s: f64) -> SimSpec {
    let mut spec = SimSpec::new();
    spec.attacks = kinds.iter().map(|&kind| Attack { kind, at_s: from_s, every_s: 0.002, until_s }).collect();
    spec
}

/// What the rig sent to anyone but the host: (to, message).
fn elsewhere(o: &SimOutcome) -> Vec<(std::net::SocketAddr, Message)> {
    o.sim.world().sent_elsewhere().iter().filter_map(|(to, b)| decode_frame(b).ok().map(|(f, _)| (*to, f.msg))).collect()
}

fn no_reading_elsewhere(o: &SimOutcome) {
    let sent = elsewhere(o);
    assert!(sent.iter().all(|(_, m)| matches!(m, Message::Refusal(_))), "the rig sent readings elsewhere: {:?}", &sent[..sent.len().min(5)]);
}

fn nothing_forged_latched(o: &SimOutcome) {
    assert!(o.rig.latched_seq.iter().all(|&s| s < FORGED_SEQ), "the rig latched a forged command");
}

#[test]
fn forged_garbage_and_spoofed_frames_drive_nothing_and_redirect_nothing() {
    let spec = attacked(&[AttackKind::Garbage, AttackKind::Forged], 0.05, 2.0);
    let o = run_sim(&spec, lqr().as_mut(), &HostConfig::new(2.0), &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    nothing_forged_latched(&o);
    no_reading_elsewhere(&o);
    // The rig's counts, taken when its episode ends (a second after the host's last command).
    o.sim.run_rig_for(1.5);
    let r = o.sim.rig_episodes()[0].rejected;
    assert!(r.unauthenticated > 100 && r.unsigned > 100, "{r:?}");
    assert!(o.report.rejected_frames > 100, "the host's guard turned away {}", o.report.rejected_frames);
    assert!(elsewhere(&o).iter().any(|(to, _)| *to == ATTACKER_ADDR), "the attacker was not told it does not authenticate");
}

#[test]
fn replayed_frames_are_refused_during_and_after_the_session() {
    // The host's frames recorded off the wire and sent again, from the
    // attacker's address and spoofing the host's: during the run, and
    // after the host's stop (the probe's "latched after the safe stop").
    let spec = attacked(&[AttackKind::Replay], 0.3, 2.5);
    let o = run_sim(&spec, lqr().as_mut(), &HostConfig::new(1.0), &AtomicBool::new(false));
    o.sim.run_rig_for(1.5);
    let rig = o.sim.rig_episodes();
    assert_eq!(o.report.reason(), &StopReason::Completed, "{}", o.report.reason());
    assert!(rig.iter().flat_map(|e| e.rejected.replayed.checked_sub(0)).max().unwrap_or(0) > 100, "{:?}", rig[0].rejected);
    let ep = &rig[0];
    let stop_seq = o.log.records.last().unwrap().command_seq;
    let t = ep.latched_seq.iter().position(|&q| q >= stop_seq.saturating_sub(2) && q != 0).expect("the stop was latched");
    assert!(ep.latched_command[t..].iter().all(|&u| u == 0.0), "the rig drove after the host's stop");
    assert!(ep.latched_seq.windows(2).all(|w| w[1] >= w[0] || w[1] == 0), "a replayed, older command was latched");
    // No replay opened a session of its own after the host's ended.
    assert_eq!(rig.len(), 1, "a replay opened a second episode");
    no_reading_elsewhere(&o);
}

#[test]
fn a_second_host_with_the_key_is_refused_with_the_session_holder_named() {
    let spec = attacked(&[AttackKind::SecondHost], 0.2, 1.5);
    let o = run_sim(&spec, lqr().as_mut(), &HostConfig::new(2.0), &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed, "host 1: {}", o.report.reason());
    nothing_forged_latched(&o);
    no_reading_elsewhere(&o);
    let refusals: Vec<_> = elsewhere(&o)
        .into_iter()
        .filter_map(|(to, m)| match m {
            Message::Refusal(r) if to == SECOND_HOST_ADDR => Some(r),
            _ => None,
        })
        .collect();
    assert!(!refusals.is_empty(), "the second host was not told");
    for r in &refusals {
        assert_eq!((r.reason, r.holder), (RefusalReason::SessionHeld, Some(HOST_ADDR)));
        assert!(r.to_string().contains("udp://10.0.0.1:40001"), "{r}");
    }
    // At most one refusal per 100 ms to one sender: 1.3 s of asking, 14 at most.
    assert!(refusals.len() <= 14, "{} refusals", refusals.len());
}

fn connect_error(spec: &SimSpec) -> String {
    let mut sim = rig::Sim::start(spec).unwrap();
    let mut cfg = HostConfig::new(1.0);
    cfg.connect_timeout_s = 0.5;
    match rig::run_loop(&mut sim.host_link, &model(), lqr().as_mut(), &cfg, None, &AtomicBool::new(false), &mut |_| {}) {
        Ok(r) => panic!("connected: {}", r.reason()),
        Err(e) => e.to_string(),
    }
}

#[test]
fn an_unsigned_host_is_refused_by_a_signed_rig_with_the_reason() {
    let mut spec = SimSpec::new();
    spec.host_security = Some(Security::Unsigned);
    let e = connect_error(&spec);
    assert!(e.contains("takes signed frames only") && e.contains("--unsigned"), "{e}");
    // Started unsigned, the rig takes it.
    let spec: SimSpec = "unsigned=1".parse().unwrap();
    let o = run_sim(&spec, lqr().as_mut(), &HostConfig::new(0.5), &AtomicBool::new(false));
    assert_eq!(o.report.reason(), &StopReason::Completed);
}

#[test]
fn a_host_with_another_key_is_told_the_keys_differ() {
    let mut spec = SimSpec::new();
    spec.host_security = Some(Security::Signed(Key::for_simulation(12345)));
    let e = connect_error(&spec);
    assert!(e.contains("different keys"), "{e}");
}

#[test]
fn a_signed_host_does_not_take_an_unsigned_rig() {
    let mut spec: SimSpec = "unsigned=1".parse().unwrap();
    spec.host_security = Some(Security::Signed(Key::for_simulation(0)));
    let e = connect_error(&spec);
    assert!(e.contains("unsigned frames arrived"), "{e}");
}

#[test]
fn a_rig_of_another_protocol_version_is_named() {
    // A version-1 rig: answers every datagram with a frame whose version byte is 1.
    let rig = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = rig.local_addr().unwrap();
    let t = std::thread::spawn(move || {
        rig.set_read_timeout(Some(std::time::Duration::from_secs(3))).unwrap();
        let mut buf = [0u8; 128];
        let mut old = rig::encode_frame(&rig::Frame { seq: 1, time_us: 0, msg: Message::Heartbeat }).as_slice().to_vec();
        old[2] = 1;
        while let Ok((_, from)) = rig.recv_from(&mut buf) {
            let _ = rig.send_to(&old, from);
        }
    });
    let mut link = rig::Link::new(Box::new(rig::UdpTransport::connect(addr).unwrap()));
    let mut cfg = HostConfig::new(1.0);
    cfg.connect_timeout_s = 0.3;
    let e = rig::run_loop(&mut link, &model(), lqr().as_mut(), &cfg, None, &AtomicBool::new(false), &mut |_| {}).unwrap_err().to_string();
    assert!(e.contains("protocol version 1, this host version 2"), "{e}");
    drop(link);
    t.join().unwrap();
}

#[test]
fn a_flood_of_forged_readings_that_starves_the_host_stops_it_naming_them() {
    // The rig goes silent at 0.5 s while forged readings keep arriving:
    // the stop names the unauthenticated frames, not a silent rig.
    let mut spec: SimSpec = "silence_at=0.5".parse().unwrap();
    spec.attacks = vec![Attack { kind: AttackKind::Forged, at_s: 0.0, every_s: 0.0005, until_s: 3.0 }];
    let o = run_sim(&spec, lqr().as_mut(), &HostConfig::new(2.0), &AtomicBool::new(false));
    assert!(matches!(o.report.reason(), StopReason::Unauthenticated { periods: 3, .. }), "{}", o.report.reason());
    assert!(o.report.reason().to_string().contains("unauthenticated frames"));
}

#[test]
fn keygen_writes_mode_0600_and_a_key_readable_by_others_is_refused() {
    let path = temp_path("keys/rig.key");
    let _ = std::fs::remove_file(&path);
    let k = rig::write_new_key(&path, false).unwrap();
    assert_eq!(std::fs::metadata(&path).unwrap().permissions().mode() & 0o777, 0o600);
    assert_eq!(rig::read_key_file(&path).unwrap(), k);
    let again = rig::write_new_key(&path, false).unwrap_err().to_string();
    assert!(again.contains("exists already"), "{again}");
    assert_eq!(rig::read_key_file(&path).unwrap(), k, "a refused keygen replaced the key");
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
    let e = rig::read_key_file(&path).unwrap_err().to_string();
    assert!(e.contains("mode 0644") && e.contains("chmod 600"), "{e}");
    let e = rig::choose_security(Some(&temp_path("keys/none.key")), false, false).unwrap_err().to_string();
    assert!(e.contains("cartpend-rig keygen") && e.contains("--unsigned"), "{e}");
}
