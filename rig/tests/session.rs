//! The step-wise session (what `cartpend.RigEnv` runs on) against the
//! simulated rig (`sim://`, virtual time: the loop waits for the caller's
//! answers in real time, and no stall of this machine reaches it): episodes end for the loop's reasons, quick
//! resets bring a fallen pendulum back (the virtual rig's assistant lifts
//! it), a caller that stops answering is caught, and every episode has its
//! complete log.

mod common;

use std::time::Duration;

use rig::StopReason;
use rig::flags;
use rig::{Event, Session, SessionOptions, StartupMode};

/// A simulated rig near upright, with the assistant.
fn serve(assist_s: f64) -> String {
    format!("sim://?initial=0,0,0.05,0&assist={assist_s}")
}

fn options(url: &str, seconds: f64, dir: &str) -> SessionOptions {
    let mut o = SessionOptions::new(url, seconds, common::temp_path(dir));
    o.startup = StartupMode::None;
    o.in_range_rad = Some(0.1);
    o.host = rig::HostConfig::new(seconds);
    o
}

/// What one episode gave: its reason, cycles answered, records, how many answers were late.
struct Episode {
    reason: StopReason,
    steps: u64,
    late: u64,
    report_cycles: u64,
    log_path: std::path::PathBuf,
    log_records: u64,
    stages: usize,
    misses: u64,
}

/// Runs one episode, answering every observation with `policy(obs, t)`.
fn episode(s: &mut Session, policy: &mut dyn FnMut(&[f64; 4], f64) -> Option<f64>) -> Episode {
    s.start_episode().unwrap();
    let (mut steps, mut late, mut stages) = (0, 0, 0);
    loop {
        match s.next_event(Duration::from_secs(30)).unwrap().expect("an event within 30 s") {
            Event::Stage(_) => stages += 1,
            Event::Observation { obs, t_s, previous_late, .. } => {
                late += previous_late as u64;
                if let Some(u) = policy(&obs, t_s) {
                    s.act(u).unwrap();
                    steps += 1;
                }
            }
            Event::Ended { report, log_path, log_records } => {
                assert!(!s.is_running());
                return Episode {
                    reason: report.reason().clone(),
                    steps,
                    late,
                    report_cycles: report.cycles,
                    log_path,
                    log_records,
                    stages,
                    misses: report.deadline_misses,
                };
            }
            Event::Failed(e) => panic!("episode failed: {e}"),
        }
    }
}

/// Runs LQR episodes until one completes. A stall of this shared VM can
/// make the loop hold a stale command long enough to lose the pendulum:
/// such an attempt, and only one that shows late answers, is run again.
fn balance(s: &mut Session, lqr: &mut Box<dyn rig::Policy>) -> Episode {
    for attempt in 1..=3 {
        let e = episode(s, &mut |o, _| Some(lqr.act(o)));
        if e.reason == StopReason::Completed || attempt == 3 {
            return e;
        }
        assert!(e.late > 0 || e.misses > 0, "lost the pendulum without a stall: {}", e.reason);
        println!("attempt {attempt}: {} after {} late answers, {} missed deadlines; again", e.reason, e.late, e.misses);
    }
    unreachable!()
}

#[test]
fn episodes_reset_and_log() {
    let url = serve(0.3);
    let mut s = Session::open(common::model(), options(&url, 3.0, "session-a")).unwrap();
    let mut lqr = rig::policy_by_name("lqr").unwrap();

    // 1. The report's LQR through the session: the run completes.
    let e1 = balance(&mut s, &mut lqr);
    assert_eq!(e1.reason, StopReason::Completed, "{}", e1.reason);
    // Every cycle with a fresh frame but the last (the stop cycle) asked
    // for a command; a cycle without one holds the previous command.
    assert!(e1.steps < e1.report_cycles);
    // A stall of this VM skips cycles or leaves them without a fresh frame.
    assert!(e1.steps >= 450, "3 s at 200 Hz: {} steps", e1.steps);
    let l1 = rig::read_log(&e1.log_path).unwrap();
    let cyc: Vec<_> = l1.records.iter().filter(|r| r.has(flags::CYCLE)).collect();
    assert_eq!(cyc.len() as u64, e1.report_cycles, "the log holds every cycle");
    assert!(e1.log_records >= e1.report_cycles);
    assert_eq!(l1.corrupt, 0);

    // 2. A quick reset, then a steady push: the pendulum falls out of range
    // (or the cart reaches the soft limit first).
    let e2 = episode(&mut s, &mut |_, _| Some(4.0));
    assert!(e2.stages >= 3, "quick reset stages: {}", e2.stages);
    assert!(
        matches!(e2.reason, StopReason::AngleOutOfRange { .. } | StopReason::SoftLimit { .. }),
        "{}",
        e2.reason
    );
    assert!(e2.log_path != e1.log_path);

    // 3. The next reset waits until the assistant lifted the fallen
    // pendulum back into range; the LQR balances again.
    let e3 = balance(&mut s, &mut lqr);
    assert_eq!(e3.reason, StopReason::Completed, "{}", e3.reason);
    let l3 = rig::read_log(&e3.log_path).unwrap();
    let first = l3.records.iter().find(|r| r.has(flags::CYCLE)).unwrap();
    assert!(first.obs[2].abs() <= 0.1, "the episode starts in range: theta {}", first.obs[2]);
    assert!(s.calibration().is_some());
}

#[test]
fn a_caller_that_stops_answering_is_stopped() {
    let url = serve(0.3);
    let o = options(&url, 10.0, "session-b");
    let mut s = Session::open(common::model(), o).unwrap();
    let mut lqr = rig::policy_by_name("lqr").unwrap();
    // Answers for 1 s, then goes silent (a hung Python process).
    let e = episode(&mut s, &mut |o, t| (t < 1.0).then(|| lqr.act(o)));
    assert!(matches!(e.reason, StopReason::DeadlineMisses { .. }), "{}", e.reason);
    // Silent from the cycle at 1 s (cycle 200): the sixth late answer in a row (cycle 205) stops it.
    assert_eq!(e.report_cycles, 206, "{} cycles", e.report_cycles);
    let l = rig::read_log(&e.log_path).unwrap();
    let last = l.records.last().unwrap();
    assert!(last.has(flags::STOP) && last.command == 0.0);
}

#[test]
fn interrupt_stops_the_episode_in_the_next_cycle() {
    let mut s = Session::open(common::model(), options(&serve(0.3), 30.0, "session-e")).unwrap();
    let mut lqr = rig::policy_by_name("lqr").unwrap();
    s.start_episode().unwrap();
    let mut steps = 0;
    let ended = loop {
        match s.next_event(Duration::from_secs(30)).unwrap().expect("an event") {
            Event::Observation { obs, .. } => {
                steps += 1;
                if steps == 300 {
                    s.interrupt(); // Ctrl-C while the caller is at work
                }
                s.act(lqr.act(&obs)).unwrap();
            }
            Event::Ended { report, log_path, .. } => break (report, log_path),
            _ => {}
        }
    };
    assert_eq!(ended.0.reason(), &StopReason::UserStop);
    assert_eq!(ended.0.cycles, 301);
    let last = *rig::read_log(&ended.1).unwrap().records.last().unwrap();
    assert!(last.has(flags::STOP) && last.command == 0.0 && last.cycle == 300);
}

#[test]
fn bad_options_are_named() {
    let m = common::model();
    let mut o = SessionOptions::new("udp://127.0.0.1:9", 10.0, common::temp_path("session-c"));
    o.action_timeout_s = 0.01;
    let e = Session::open(m, o.clone()).err().unwrap();
    assert!(matches!(&e, rig::Error::Config { field, .. } if field == "action_timeout_s"), "{e:?}");
    assert!(e.to_string().starts_with("action_timeout_s: must be in (0, 0.005)"), "{e}");
    o.action_timeout_s = 0.002;
    o.episode_s = f64::NAN;
    assert!(Session::open(m, o.clone()).err().unwrap().to_string().starts_with("episode_s:"));
    o.episode_s = 1.0;
    o.in_range_rad = Some(2.0);
    assert!(Session::open(m, o.clone()).err().unwrap().to_string().starts_with("in_range_rad:"));
    o.in_range_rad = None;
    o.rig = "tcp://x".into();
    assert!(matches!(Session::open(m, o).err().unwrap(), rig::Error::Config { .. }));
    let mut o9 = SessionOptions::new("udp://127.0.0.1:9", 1.0, common::temp_path("session-d"));
    // No key file here: a rig on a private cable (nothing listens anyway).
    o9.unsigned = true;
    let mut s = Session::open(m, o9).unwrap();
    // The bindings raise RuntimeError for the one, ValueError for the other, by variant.
    let e = s.act(1.0).unwrap_err();
    assert!(matches!(e, rig::Error::Session(_)) && e.to_string().contains("reset()"), "{e:?}");
    let e = s.act(f64::NAN).unwrap_err();
    assert!(matches!(&e, rig::Error::Config { field, .. } if field == "command"), "{e:?}");
    assert!(e.to_string().starts_with("command: must be finite"), "{e}");
}
