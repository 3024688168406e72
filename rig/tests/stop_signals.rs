//! Every terminating signal a handler can catch stops `cartpend-rig deploy`
//! as Ctrl-C does: exit 2 "stopped by the user", the log's last record the
//! stop with the command zero (issue 34: SIGQUIT, SIGALRM or SIGUSR1 ended
//! the run with no stop record, the last command 3.09 A). On `sim://`, in
//! virtual time: the signal lands once the loop runs (its first status
//! line), whatever this machine's load; no stall can end the run first.

mod common;

use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};

use rig::flags;

const BIN: &str = env!("CARGO_BIN_EXE_cartpend-rig");

/// Runs a week-long deploy, sends `sig` after its first status line; its
/// exit code, its output and its log.
fn deploy_then(sig: i32, log: &std::path::Path) -> (Option<i32>, String, rig::LogContents) {
    let mut cmd = Command::new(BIN);
    cmd.args(["deploy", "--rig", "sim://", "--seconds", "604800", "--status-every", "30", "--log"])
        .arg(log)
        .stdout(Stdio::piped())
        .stderr(Stdio::null());
    // A suite run under `nohup` or in a background job inherits some of them
    // ignored, and deploy rightly leaves an ignored signal ignored: the test
    // is about a process that gets them.
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            libc::signal(sig, libc::SIG_DFL);
            Ok(())
        });
    }
    let mut child = cmd
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        assert!(out.read_line(&mut line).unwrap() > 0, "signal {sig}: the deploy ended before its first status line:\n{seen}");
        seen += &line;
        if line.starts_with("t ") {
            break;
        }
    }
    // SAFETY: a signal to our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
    out.read_to_string(&mut seen).unwrap();
    let code = child.wait().unwrap().code();
    (code, seen, rig::read_log(log).unwrap())
}

#[test]
fn every_catchable_terminating_signal_stops_the_deploy_safely() {
    let dir = common::temp_path("stop-signals");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut signals = vec![
        ("SIGQUIT", libc::SIGQUIT),
        ("SIGALRM", libc::SIGALRM),
        ("SIGUSR1", libc::SIGUSR1),
        ("SIGUSR2", libc::SIGUSR2),
        ("SIGVTALRM", libc::SIGVTALRM),
        ("SIGPROF", libc::SIGPROF),
        ("SIGXCPU", libc::SIGXCPU),
        ("SIGXFSZ", libc::SIGXFSZ),
        ("SIGIO", libc::SIGIO),
        ("SIGPWR", libc::SIGPWR),
        ("SIGSTKFLT", libc::SIGSTKFLT),
        ("SIGTERM", libc::SIGTERM),
    ];
    signals.push(("SIGRTMIN", libc::SIGRTMIN()));
    signals.push(("SIGRTMAX", libc::SIGRTMAX()));
    for (name, sig) in signals {
        let log = dir.join(format!("{name}.log"));
        let (code, out, l) = deploy_then(sig, &log);
        assert_eq!(code, Some(2), "{name}: killed by it, or not a stop:\n{out}");
        assert!(out.contains("stopped by the user"), "{name}:\n{out}");
        let last = l.records.last().unwrap();
        assert!(last.has(flags::STOP) && last.command == 0.0 && last.set_point_code == 0, "{name}: last record {last:?}");
        assert!(last.t_s < 604_800.0, "{name}: ran to its end");
    }
}
