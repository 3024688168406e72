//! The `cartpend-rig` binary: help on every subcommand, and the log's crash
//! safety: `kill -9` the deploy mid-run, and every cycle up to the last
//! flush (at most 1 s before the kill) reads back. `CARTPEND_RIG=PATH` runs
//! them on another `cartpend-rig`: `make test-realtime` runs them on the
//! wheel's console script too (the tool inside the Python extension).

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

static BIN: std::sync::LazyLock<String> =
    std::sync::LazyLock::new(|| std::env::var("CARTPEND_RIG").unwrap_or_else(|_| env!("CARGO_BIN_EXE_cartpend-rig").to_string()));

/// Until a virtual rig just spawned listens: a console script starts Python first.
fn until_the_rig_listens() {
    let console_script = std::env::var("CARTPEND_RIG").is_ok();
    std::thread::sleep(Duration::from_millis(if console_script { 3000 } else { 300 }));
}

#[test]
fn every_subcommand_has_help() {
    for args in [&["--help"][..], &["virtual-rig", "--help"], &["deploy", "--help"], &["log", "--help"], &["log", "export", "--help"], &["log", "info", "--help"]] {
        let out = Command::new(BIN.as_str()).args(args).output().unwrap();
        assert!(out.status.success(), "{args:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("Usage"), "{args:?}: {text}");
    }
    let out = Command::new(BIN.as_str()).args(["deploy", "--rig", "tcp://x", "--log", "/dev/null"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected udp://HOST:PORT or serial:///dev/PATH"));
}

fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Real time (the kill lands at a wall-clock moment): `make test-realtime`.
#[test]
#[ignore = "real time: make test-realtime"]
fn kill_9_mid_run_leaves_a_readable_log_up_to_the_last_flush() {
    let port = free_udp_port();
    let dir = std::env::temp_dir().join(format!("cartpend-rig-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log_path = dir.join("crash.log");
    let csv_path = dir.join("crash.csv");
    let mut rig = Command::new(BIN.as_str())
        .args(["virtual-rig", "--udp", &format!("127.0.0.1:{port}"), "--episodes", "1", "--idle-timeout", "10"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    until_the_rig_listens();
    let mut deploy = Command::new(BIN.as_str())
        .args(["deploy", "--policy", "lqr", "--rig", &format!("udp://127.0.0.1:{port}"), "--seconds", "20"])
        // Tolerant of this shared machine's stalls: the test is about the log.
        .args(["--angle-range", "3.0", "--status-every", "0", "--sensor-timeout-periods", "200", "--max-misses", "100000", "--log"])
        .arg(&log_path)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Records reach the file at the first flush, at most 0.5 s after the loop starts.
    let header_len = 200;
    let t_seen = loop {
        let len = std::fs::metadata(&log_path).map(|m| m.len()).unwrap_or(0);
        if len > header_len + 10 * rig::RECORD_LEN as u64 {
            break Instant::now();
        }
        assert!(deploy.try_wait().unwrap().is_none(), "deploy ended before writing records");
        std::thread::sleep(Duration::from_millis(5));
    };
    std::thread::sleep(Duration::from_millis(2500));
    deploy.kill().unwrap(); // SIGKILL
    let killed_after_s = t_seen.elapsed().as_secs_f64();
    deploy.wait().unwrap();
    let l = rig::read_log(&log_path).unwrap();
    let cycles: Vec<_> = l.records.iter().filter(|r| r.has(rig::flags::CYCLE)).collect();
    for (i, r) in cycles.iter().enumerate() {
        assert_eq!(r.cycle, i as u64, "cycles up to the last flush are all there");
    }
    assert_eq!(l.corrupt, 0);
    let last_t = cycles.last().unwrap().t_s;
    // The loop ran at least `killed_after_s` before the kill; all but the last
    // flush interval of it must be on disk.
    assert!(last_t >= killed_after_s - 1.0, "log ends at {last_t:.3} s, kill came {killed_after_s:.3} s after the first records");
    println!("killed {killed_after_s:.3} s after the first records; log holds {} cycles up to {last_t:.3} s, {} torn bytes", cycles.len(), l.torn_bytes);
    // The crashed log still exports.
    let out = Command::new(BIN.as_str()).args(["log", "export"]).arg(&log_path).arg("--csv").arg(&csv_path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    assert!(csv.starts_with("t,u,x,theta,x_dot,theta_dot,"));
    assert!(csv.lines().count() > 100);
    // The rig ends its episode a second after the host went quiet, then exits.
    let end = Instant::now() + Duration::from_secs(10);
    while rig.try_wait().unwrap().is_none() {
        if Instant::now() > end {
            rig.kill().unwrap();
            panic!("the virtual rig did not exit after its episode");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Starts a virtual rig and a deploy against it (tolerant of stalls), and
/// waits until the deploy's log holds records.
fn rig_and_deploy(dir: &std::path::Path, name: &str, stdout: Stdio) -> (std::process::Child, std::process::Child, std::path::PathBuf) {
    let port = free_udp_port();
    let log_path = dir.join(format!("{name}.log"));
    let rig = Command::new(BIN.as_str())
        .args(["virtual-rig", "--udp", &format!("127.0.0.1:{port}"), "--episodes", "1", "--idle-timeout", "10", "--initial", "0,0,3.14159,0"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    until_the_rig_listens();
    let deploy = Command::new(BIN.as_str())
        .args(["deploy", "--policy", "lqr", "--rig", &format!("udp://127.0.0.1:{port}"), "--seconds", "30", "--angle-range", "3.14"])
        .args(["--status-every", "0.05", "--sensor-timeout-periods", "200", "--max-misses", "100000", "--log"])
        .arg(&log_path)
        .stdout(stdout)
        .spawn()
        .unwrap();
    let end = Instant::now() + Duration::from_secs(20);
    while std::fs::metadata(&log_path).map(|m| m.len()).unwrap_or(0) < 200 + 20 * rig::RECORD_LEN as u64 {
        assert!(Instant::now() < end, "no records within 20 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    (rig, deploy, log_path)
}

/// SIGTERM and SIGHUP get the safe stop of Ctrl-C: the log ends with the stop, command 0.
#[test]
#[ignore = "real time: make test-realtime"]
fn sigterm_and_sighup_stop_safely() {
    let dir = std::env::temp_dir().join(format!("cartpend-rig-sig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (sig, name) in [(libc::SIGTERM, "term"), (libc::SIGHUP, "hup")] {
        let (mut rig, mut deploy, log_path) = rig_and_deploy(&dir, name, Stdio::null());
        unsafe { libc::kill(deploy.id() as i32, sig) };
        let st = deploy.wait().unwrap();
        assert!(st.code().is_some(), "{name}: killed by the signal instead of stopping");
        let l = rig::read_log(&log_path).unwrap();
        let last = l.records.last().unwrap();
        assert!(last.has(rig::flags::STOP) && last.command == 0.0, "{name}: no stop record");
        let _ = rig.wait();
    }
}

/// Killing the process that started `cartpend-rig deploy` (as `cartpend
/// deploy` does, here a shell) with SIGKILL stops the loop safely: the
/// kernel sends it SIGTERM (`PR_SET_PDEATHSIG`), handled as Ctrl-C. Before,
/// the loop was re-parented to init and drove the rig until `--seconds` ran out.
#[test]
#[ignore = "real time: make test-realtime"]
fn the_loop_dies_safely_with_its_killed_parent() {
    let dir = std::env::temp_dir().join(format!("cartpend-rig-orphan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let port = free_udp_port();
    let log_path = dir.join("orphan.log");
    let mut rig = Command::new(BIN.as_str())
        .args(["virtual-rig", "--udp", &format!("127.0.0.1:{port}"), "--episodes", "1", "--idle-timeout", "10", "--initial", "0,0,3.14159,0"])
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    until_the_rig_listens();
    let deploy = format!(
        "{} deploy --policy lqr --rig udp://127.0.0.1:{port} --seconds 60 --angle-range 3.14 --status-every 0 \
         --sensor-timeout-periods 200 --max-misses 100000 --log {} >/dev/null & echo $!; wait",
        *BIN,
        log_path.display()
    );
    let mut parent = Command::new("sh").args(["-c", &deploy]).stdout(Stdio::piped()).spawn().unwrap();
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(parent.stdout.take().unwrap()), &mut line).unwrap();
    let child: i32 = line.trim().parse().unwrap();
    let end = Instant::now() + Duration::from_secs(20);
    while std::fs::metadata(&log_path).map(|m| m.len()).unwrap_or(0) < 200 + 20 * rig::RECORD_LEN as u64 {
        assert!(Instant::now() < end, "no records within 20 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    parent.kill().unwrap(); // SIGKILL
    parent.wait().unwrap();
    // Gone (or a zombie waiting for init) well before its 60 s are up.
    let gone = |pid: i32| std::fs::read_to_string(format!("/proc/{pid}/stat")).map_or(true, |s| s.split(' ').nth(2) == Some("Z"));
    let end = Instant::now() + Duration::from_secs(10);
    while !gone(child) {
        assert!(Instant::now() < end, "the loop still runs 10 s after its parent was killed");
        std::thread::sleep(Duration::from_millis(20));
    }
    let l = rig::read_log(&log_path).unwrap();
    let last = l.records.last().unwrap();
    assert!(last.has(rig::flags::STOP) && last.command == 0.0, "no safe stop: last command {}", last.command);
    let _ = rig.wait();
    std::fs::remove_dir_all(&dir).ok();
}

/// A closed stdout (`| head -2`) does not take the loop down.
#[test]
#[ignore = "real time: make test-realtime"]
fn a_closed_stdout_does_not_panic_the_loop() {
    let dir = std::env::temp_dir().join(format!("cartpend-rig-pipe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (mut rig, mut deploy, log_path) = rig_and_deploy(&dir, "pipe", Stdio::piped());
    drop(deploy.stdout.take()); // the reader goes away
    std::thread::sleep(Duration::from_millis(500));
    assert!(deploy.try_wait().unwrap().is_none(), "the deploy died with its stdout");
    unsafe { libc::kill(deploy.id() as i32, libc::SIGINT) };
    let st = deploy.wait().unwrap();
    assert_ne!(st.code(), Some(101), "panicked");
    let last = *rig::read_log(&log_path).unwrap().records.last().unwrap();
    assert!(last.has(rig::flags::STOP));
    let _ = rig.wait();
}
