"""Issue 34, part 4 (Python side): every signal that would end `cartpend deploy` ends the run with a
safe stop (the log's last record is the STOP, command zero), on the `--python-policy` path (the loop
in this process) and on the forwarded one (`cartpend-rig` as a child), also when the signal is sent
to the Python process alone (`kill -INT PID`, not a terminal's Ctrl-C to the whole group).

Both run on the virtual rig in virtual time (`sim://`): no stall of this machine can stop a run
first, and the signal lands at a point the test chooses (the policy sends it itself, or the test
after the child's first status line), not at a wall-clock moment."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import textwrap

import pytest

from cartpend.cli import main as cli_main

SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT", "SIGALRM", "SIGUSR1")


def _last_record(log, capfd) -> tuple[bool, float, float]:
    """(stop flag, t, command) of the log's last record, from `cartpend log info`."""
    capfd.readouterr()
    assert cli_main(["log", "info", str(log)]) == 0
    out = capfd.readouterr().out
    m = re.search(r"last record: cycle \d+, t ([-\d.]+) s, (stop|no stop), command (\S+)", out)
    assert m, out
    return m.group(2) == "stop", float(m.group(1)), float(m.group(3))


# The deploy command with --python-policy, once per signal in one process, its policy replaced by
# the report's LQR that sends this process the signal at its 50th call (no model needed: the policy
# is what the loop calls). A signal that ended the process would end the script there.
PYTHON_POLICY_RUNS = textwrap.dedent('''
    import os, signal, sys
    from cartpend import _core
    from cartpend.cli import deploy, main

    lqr = _core.Controller("lqr-current-deadzone")
    for name in sys.argv[2:]:
        calls = [0]

        def policy(reading, sig=getattr(signal, name)):
            calls[0] += 1
            if calls[0] == 50:
                os.kill(os.getpid(), sig)
            return lqr.command(reading)

        deploy._python_policy = lambda path, profile: policy
        code = main(["deploy", "--python-policy", "--policy", "model.zip", "--rig", "sim://", "--seconds", "3600",
                     "--log", os.path.join(sys.argv[1], name + ".log"), "--status-every", "0"])
        print(f"{name} exit {code}", flush=True)
''')


def _signals_at_their_defaults() -> None:
    """In the child before it starts: a suite run under `nohup` or from a background job inherits
    SIGHUP (or SIGINT and SIGQUIT) ignored, and deploy rightly leaves an ignored signal ignored; the
    test is about a process that gets them."""
    for name in SIGNALS:
        signal.signal(getattr(signal, name), signal.SIG_DFL)


def test_python_policy_deploy_stops_safely_on_every_signal(tmp_path, capfd):
    """Before: SIGTERM, SIGHUP, SIGQUIT, SIGALRM and SIGUSR1 ended Python at once, with the log's
    last record "no stop" and the last command latched on the rig."""
    r = subprocess.run([sys.executable, "-c", PYTHON_POLICY_RUNS, str(tmp_path), *SIGNALS], capture_output=True,
                       text=True, timeout=900, preexec_fn=_signals_at_their_defaults)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    assert r.stdout.count("stopped by the user") == len(SIGNALS), r.stdout
    for sig in SIGNALS:
        assert f"{sig} exit 2" in r.stdout, r.stdout
        stop, t, command = _last_record(tmp_path / f"{sig}.log", capfd)
        assert stop and command == 0.0 and t < 3600, (sig, stop, t, command)


def test_every_stop_signal_is_passed_on_as_one_the_tool_stops_safely_on():
    from cartpend.cli._forward import PASSED

    safe = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}  # cartpend-rig's Ctrl-C handler takes these
    assert {s.name for s in PASSED} == set(SIGNALS) and set(PASSED.values()) <= safe


@pytest.mark.parametrize("sig", ["SIGINT", "SIGUSR1"])  # as is, and passed on as SIGTERM (SIGQUIT, SIGALRM alike)
def test_a_signal_to_the_python_parent_alone_stops_the_forwarded_run_safely(sig, tmp_path, capfd):
    """`cartpend deploy --policy lqr` runs `cartpend-rig deploy` as a child. A signal sent to the
    Python process alone was swallowed (SIGINT: the run went on to "run completed") or ended
    Python with the child left to the kernel's parent-death signal (SIGQUIT, SIGALRM, SIGUSR1).
    Now it is passed on and waited for: the child stops safely and its exit status is ours."""
    log = tmp_path / "run.log"
    proc = subprocess.Popen([sys.executable, "-m", "cartpend", "deploy", "--policy", "lqr", "--rig", "sim://",
                             "--seconds", "604800", "--log", str(log), "--status-every", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            preexec_fn=_signals_at_their_defaults)
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("t "):  # the first status line: the loop runs
                break
        assert lines and lines[-1].startswith("t "), "".join(lines)
        proc.send_signal(getattr(signal, sig))  # to the Python process only (its own session)
        out = proc.stdout.read()
        code = proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert code == 2, f"{sig}: exit {code}\n{''.join(lines)}{out}"
    assert "stopped by the user" in out, out
    stop, t, command = _last_record(log, capfd)
    assert stop and command == 0.0 and t < 604800, (sig, stop, t, command)
