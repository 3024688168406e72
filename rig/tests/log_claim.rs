//! One writer per log (issue 34: "two deploys sharing --log each reported
//! 601 records, but the file holds one run"; "each new RigEnv starts at
//! episode-0001.log again"). A second writer of a log is refused, naming
//! the first; a deploy is refused before it connects; a session numbers its
//! episode logs after the ones in its directory and never writes over one,
//! also beside another session on the same directory. All on `sim://`.

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use rig::{flags, DeployOptions, Event, LogClaim, LogWriter, Meta, Record, Session, SessionOptions, StartupMode};

fn dir(name: &str) -> PathBuf {
    let d = common::temp_path(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn entries(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_second_writer_of_a_log_is_refused_until_the_first_is_done() {
    let d = dir("claim-writers");
    let path = d.join("run.log");
    let mut first = LogWriter::create(&path, &Meta::new()).unwrap();
    first.append(Record { flags: flags::CYCLE, ..Default::default() });
    let e = LogWriter::create(&path, &Meta::new()).err().expect("a second writer of run.log");
    assert_eq!(e.kind(), std::io::ErrorKind::ResourceBusy, "{e}");
    let e = LogClaim::take("--log", &path).err().expect("a second claim").to_string();
    let who = format!("another run (process {}) is writing this log", std::process::id());
    assert!(e.contains("--log") && e.contains("run.log") && e.contains(&who), "{e}");
    assert_eq!(first.finish().unwrap(), 1);
    // The claim ended with the log: nothing is left beside it, and the next writer may start.
    assert_eq!(entries(&d), ["run.log"]);
    let second = LogWriter::create(&path, &Meta::new()).unwrap();
    drop(second);
    assert_eq!(rig::read_log(&path).unwrap().records.len(), 1, "a writer that got no record leaves the log as it was");
    assert_eq!(entries(&d), ["run.log"]);
}

#[test]
fn a_second_deploy_on_a_log_in_use_is_refused_before_it_connects() {
    let d = dir("claim-deploys");
    let log = d.join("run.log");
    let stop = Arc::new(AtomicBool::new(false));
    let first_opts = DeployOptions::new("sim://", 604_800.0, log.clone());
    let first = {
        let (opts, stop) = (first_opts.clone(), stop.clone());
        std::thread::spawn(move || rig::deploy(&opts, rig::policy_by_name("lqr").unwrap(), stop, &|_| {}))
    };
    let t0 = Instant::now();
    while !log.exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "the first deploy wrote no record in 60 s");
        std::thread::sleep(Duration::from_millis(10));
    }
    // A dead port: a deploy that connected first would fail on the silent rig instead.
    let second_opts = DeployOptions::new("udp://127.0.0.1:9", 1.0, log.clone());
    let e = match rig::deploy(&second_opts, rig::policy_by_name("lqr").unwrap(), Arc::new(AtomicBool::new(false)), &|_| {}) {
        Ok(_) => panic!("the second deploy ran"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("--log") && e.contains("is writing this log"), "{e}");
    stop.store(true, Ordering::Relaxed);
    let done = first.join().unwrap().unwrap();
    let l = rig::read_log(&log).unwrap();
    assert_eq!(l.records.len() as u64, done.log_records, "the log holds the first run whole");
    assert!(l.records.last().unwrap().has(flags::STOP));
    assert_eq!(entries(&d), ["run.log"]);
}

fn session_options(dir: &Path) -> SessionOptions {
    // The assistant lifts a fallen pendulum back for the next episode's start-up.
    let mut o = SessionOptions::new("sim://?initial=0,0,0.05,0&assist=0.3", 0.05, dir.to_path_buf());
    o.startup = StartupMode::None;
    o.in_range_rad = Some(0.1);
    o.host = rig::HostConfig::new(0.05);
    o
}

/// Runs the started episode to its end, answering 0; its log's path.
fn finish_episode(s: &mut Session) -> PathBuf {
    loop {
        match s.next_event(Duration::from_secs(30)).unwrap().expect("an event within 30 s") {
            Event::Observation { .. } => s.act(0.0).unwrap(),
            Event::Ended { log_path, .. } => return log_path,
            Event::Stage(_) => {}
            Event::Failed(e) => panic!("episode failed: {e}"),
        }
    }
}

#[test]
fn sessions_number_their_logs_after_the_ones_there_and_never_share_one() {
    let d = dir("claim-sessions");
    std::fs::write(d.join("episode-0001.log"), b"an earlier session's log").unwrap();
    let mut a = Session::open(common::model(), session_options(&d)).unwrap();
    let mut b = Session::open(common::model(), session_options(&d)).unwrap();
    a.start_episode().unwrap();
    b.start_episode().unwrap(); // while a's runs, on the same directory
    let (la, lb) = (finish_episode(&mut a), finish_episode(&mut b));
    assert_eq!((la.file_name().unwrap(), lb.file_name().unwrap()), ("episode-0002.log".as_ref(), "episode-0003.log".as_ref()));
    a.start_episode().unwrap();
    assert_eq!(finish_episode(&mut a).file_name().unwrap(), "episode-0004.log");
    assert_eq!(std::fs::read(d.join("episode-0001.log")).unwrap(), b"an earlier session's log");
    for n in 2..=4 {
        let l = rig::read_log(&d.join(format!("episode-{n:04}.log"))).unwrap();
        assert!(l.records.last().unwrap().has(flags::STOP), "episode {n}");
    }
    // A new session goes on after them.
    let mut c = Session::open(common::model(), session_options(&d)).unwrap();
    c.start_episode().unwrap();
    assert_eq!(finish_episode(&mut c).file_name().unwrap(), "episode-0005.log");
    assert_eq!(entries(&d).len(), 5, "{:?}", entries(&d));
}
