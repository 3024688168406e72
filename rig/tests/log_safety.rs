//! The run log never destroys an input and never lets a run go on
//! unrecorded (issue 34): `--log` naming the profile or the policy file (by
//! any path, links too), a FIFO or a device is refused before the run; a
//! run that fails to start leaves an earlier log as it was; a log that
//! cannot be written (disk full, I/O error) stops the run safely, with the
//! reason, and never panics.

mod common;

use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use common::*;
use rig::{flags, HostConfig, Meta, Record, RecordSink, SimSpec, StopReason};

const BIN: &str = env!("CARGO_BIN_EXE_cartpend-rig");

fn dir(name: &str) -> PathBuf {
    let d = temp_path(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `cartpend-rig ARGS`; its output, after at most 60 s (a hang is a failure, not a wait).
fn rig_cmd(args: &[&str]) -> (bool, String) {
    let mut child = Command::new(BIN).args(args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    let t0 = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed() > Duration::from_secs(60) {
            child.kill().unwrap();
            panic!("cartpend-rig {args:?} hung");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr))
}

fn shipped_policy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../py-bindings/python/cartpend/pretrained/ppo-balance-current.policy.json")
}

fn entries(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_log_naming_an_input_a_fifo_or_a_device_is_refused_and_the_input_kept() {
    let d = dir("log-inputs");
    let profile = d.join("rig.toml");
    std::fs::copy(Path::new(env!("CARGO_MANIFEST_DIR")).join("../env-core/profiles/report-rig.toml"), &profile).unwrap();
    let policy = d.join("policy.json");
    std::fs::copy(shipped_policy(), &policy).unwrap();
    std::os::unix::fs::symlink(&policy, d.join("link.json")).unwrap();
    let (p, pol) = (profile.to_str().unwrap(), policy.to_str().unwrap());
    let before = (std::fs::read(&profile).unwrap(), std::fs::read(&policy).unwrap());
    let link = d.join("link.json");
    let other_name = d.join(".").join("rig.toml");
    for (log, what) in [(p, "the profile"), (other_name.to_str().unwrap(), "the profile by another path"), (pol, "the policy"), (link.to_str().unwrap(), "a link to the policy")] {
        let (ok, out) = rig_cmd(&["deploy", "--rig", "sim://", "--seconds", "1", "--status-every", "0", "--profile", p, "--policy", pol, "--log", log]);
        assert!(!ok && out.contains("--log") && out.contains("is the input"), "{what}: {out}");
    }
    assert_eq!((std::fs::read(&profile).unwrap(), std::fs::read(&policy).unwrap()), before);
    // A FIFO hung in open() before, deaf to every signal.
    let fifo = d.join("fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    for log in [fifo.to_str().unwrap(), "/dev/null", "/dev/full"] {
        let (ok, out) = rig_cmd(&["deploy", "--rig", "sim://", "--seconds", "1", "--status-every", "0", "--log", log]);
        assert!(!ok && out.contains("is not a regular file"), "{log}: {out}");
    }
    // A directory that takes no new file is refused before the run (and its start-up) begins.
    let (ok, out) = rig_cmd(&["deploy", "--rig", "sim://", "--seconds", "1", "--startup", "--log", "/proc/cartpend.log"]);
    assert!(!ok && out.contains("cannot create a file in its directory") && !out.contains("start-up "), "{out}");
}

#[test]
fn a_run_that_fails_to_start_leaves_an_earlier_log_as_it_was() {
    let d = dir("log-kept");
    let log = d.join("run.log");
    let (ok, out) = rig_cmd(&["deploy", "--rig", "sim://", "--seconds", "1", "--status-every", "0", "--log", log.to_str().unwrap()]);
    assert!(ok, "{out}");
    let earlier = std::fs::read(&log).unwrap();
    assert!(rig::read_log(&log).unwrap().records.len() > 100);
    // A dead port: the host says hello, nobody answers, the run never starts.
    let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let rig = format!("udp://127.0.0.1:{port}");
    let (ok, out) = rig_cmd(&["deploy", "--rig", &rig, "--unsigned", "--seconds", "1", "--status-every", "0", "--log", log.to_str().unwrap()]);
    assert!(!ok && out.contains("udp://127.0.0.1"), "{out}");
    assert_eq!(std::fs::read(&log).unwrap(), earlier, "the earlier log was touched");
    assert_eq!(entries(&d), ["run.log"], "nothing left beside it");
    // A run that starts replaces it.
    let (ok, out) = rig_cmd(&["deploy", "--rig", "sim://", "--seconds", "2", "--status-every", "0", "--log", log.to_str().unwrap()]);
    assert!(ok, "{out}");
    assert!(rig::read_log(&log).unwrap().records.len() > 300);
    assert_eq!(entries(&d), ["run.log"]);
}

/// Memory that takes `ok` records, then fails as a full disk does (and
/// keeps what comes after, to show what the stop wrote).
struct FillsUp {
    records: Vec<Record>,
    ok: usize,
}

impl RecordSink for FillsUp {
    fn append(&mut self, r: Record) {
        self.records.push(r);
    }
    fn failure(&self) -> Option<String> {
        (self.records.len() >= self.ok).then(|| "No space left on device (os error 28)".to_string())
    }
}

#[test]
fn a_log_that_cannot_be_written_stops_the_run_safely_with_the_reason() {
    // Before: the run drove on to its end with the log stopped at 2.7 s.
    let mut sim = rig::Sim::start(&SimSpec::new()).unwrap();
    let mut sink = FillsUp { records: Vec::new(), ok: 300 };
    let mut policy = lqr();
    let cfg = HostConfig::new(6.0);
    let rep = rig::run_loop(&mut sim.host_link, &model(), policy.as_mut(), &cfg, Some(&mut sink), &AtomicBool::new(false), &mut |_| {}).unwrap();
    match rep.reason() {
        StopReason::LogFailed(why) => assert!(why.contains("No space left"), "{why}"),
        r => panic!("expected a log stop, got {r}"),
    }
    assert!(rep.reason().to_string().contains("the log cannot be written"));
    sim.run_rig_for(0.1);
    let last = sink.records.last().unwrap();
    assert!(last.has(flags::STOP) && last.command == 0.0 && last.set_point_code == 0);
    assert!(last.t_s < 1.6, "stopped at {} s, in the cycle after the failure", last.t_s);
    let rig = sim.rig_episodes().into_iter().next().unwrap();
    let first_stop_seq = last.command_seq - 2;
    let t = rig.latched_seq.iter().position(|&s| s >= first_stop_seq).expect("the rig latched the stop");
    assert!(rig.latched_command[t..].iter().all(|&u| u == 0.0), "the motor is at zero from tick {t} on");
}

/// Takes `ok` bytes, then writes to /dev/full: the kernel's own "No space left on device".
struct ThenDevFull {
    ok: usize,
    full: std::fs::File,
}

impl Write for ThenDevFull {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        if self.ok >= b.len() {
            self.ok -= b.len();
            return Ok(b.len());
        }
        self.full.write(b)
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_writer_reports_a_full_disk_and_never_panics() {
    let meta = Meta::new();
    let full = || std::fs::OpenOptions::new().write(true).open("/dev/full").unwrap();
    // Full from the start: the log cannot be created, and says why.
    let e = rig::LogWriter::to_writer(Box::new(full()), &meta).err().expect("a log on /dev/full");
    assert_eq!(e.raw_os_error(), Some(libc::ENOSPC), "{e}");
    // Full after the header and 10 records.
    let header = rig::log_header_bytes(&meta).len();
    let mut w = rig::LogWriter::to_writer(Box::new(ThenDevFull { ok: header + 10 * rig::RECORD_LEN, full: full() }), &meta).unwrap();
    for i in 0..50 {
        w.append(Record { cycle: i, ..Default::default() });
    }
    let (_, r) = w.finish_counted();
    let e = r.expect_err("a full disk is an error");
    assert!(e.to_string().contains("log write failed") && e.to_string().contains("No space left on device"), "{e}");
}
