"""Issue 5, Python side: Python policies in the Rust 200 Hz loop, against the simulated rig (`sim://`, virtual time)."""

from __future__ import annotations

import csv

import pytest

from cartpend import _core
from cartpend.cli import main as cli_main


@pytest.fixture
def virtual_rig():
    return "sim://"


def test_python_callable_lqr_balances_through_the_rust_loop(virtual_rig, tmp_path):
    lqr = _core.Controller("lqr-current-deadzone")
    calls = []

    def policy(obs):
        calls.append(obs)
        return lqr.command(obs)

    log = tmp_path / "run.log"
    rep = _core.deploy_policy(virtual_rig, 5.0, str(log), policy, name="py-lqr", status_every_s=0.0)
    assert not rep["safety_stop"], rep["reason"]
    # Virtual time: every cycle runs, and each but the closing one asks the policy.
    assert rep["cycles"] == 1001 and len(calls) == 1000
    assert rep["log_records"] >= rep["cycles"]  # one record per rig sample, drained ones included
    assert rep["max_abs_theta_rad"] < 0.5
    out = tmp_path / "run.csv"
    assert cli_main(["log", "export", str(log), "--csv", str(out)]) == 0
    rows = list(csv.DictReader(open(out)))
    assert list(rows[0])[:4] == ["t", "u", "x", "theta"]
    # One row per rig sample; the rows marked as acted on are the policy's calls
    # (the closing cycle, which sends the final zero, may be marked too), and
    # the last row belongs to the last cycle.
    assert 0 <= sum(int(r["acted"]) for r in rows) - len(calls) <= 1
    assert int(rows[-1]["cycle"]) == rep["cycles"] - 1
    t = [float(r["t"]) for r in rows]
    assert all(b > a for a, b in zip(t, t[1:]))


def test_a_raising_policy_stops_the_run_safely_with_the_log_intact(virtual_rig, tmp_path):
    n = {"k": 0}

    def policy(obs):
        n["k"] += 1
        if n["k"] > 20:
            raise RuntimeError("policy crashed")
        return 0.0

    log = tmp_path / "run.log"
    rep = _core.deploy_policy(virtual_rig, 5.0, str(log), policy, status_every_s=0.0)
    assert rep["safety_stop"]
    assert n["k"] == 21, rep["reason"]
    assert rep["log_records"] >= rep["cycles"]  # one record per rig sample, drained ones included


def test_cartpend_deploy_runs_an_sb3_model(virtual_rig, tmp_path):
    model = tmp_path / "ppo.zip"
    assert cli_main(["train", "--steps", "512", "--n-envs", "2", "--out", str(model), "--eval-seeds", "1", "--eval-seconds", "1", "--quiet"]) == 0
    log = tmp_path / "sb3.log"
    # A barely trained policy may well drop the pendulum: then the run ends in a
    # safety stop (exit 2, as cartpend-rig deploy); either way every cycle is logged.
    code = cli_main(["deploy", "--policy", str(model), "--rig", virtual_rig, "--seconds", "2", "--log", str(log), "--status-every", "0",
                     ])
    assert code in (0, 2)
    out = tmp_path / "sb3.csv"
    assert cli_main(["log", "export", str(log), "--csv", str(out)]) == 0
    assert len(list(csv.DictReader(open(out)))) > 10


def test_deploy_rejects_a_non_callable_policy(tmp_path):
    with pytest.raises(ValueError, match="policy"):
        _core.deploy_policy("udp://127.0.0.1:9", 1.0, str(tmp_path / "x.log"), 42)


def test_live_streams_through_both_routes_and_a_bad_address_is_refused_by_name(virtual_rig, tmp_path, capfd):
    """`cartpend deploy --live` (issue 35 part 4): the Python policy's route takes it to the Rust
    loop (the stream ran and dropped nothing); a bad address is refused by name on both routes,
    before the rig is connected (no log made). tests: rig/tests/live_stream.rs reads a stream."""
    lqr = _core.Controller("lqr-current-deadzone")
    log = tmp_path / "live.log"
    rep = _core.deploy_policy(virtual_rig, 2.0, str(log), lqr.command, status_every_s=0.0, live="127.0.0.1:0")
    assert not rep["safety_stop"], rep["reason"]
    assert f"live stream: {rep['log_records']} records sent, 0 dropped (the stream fell behind)" in rep["summary"]
    assert "live: Foxglove WebSocket server on ws://127.0.0.1:" in capfd.readouterr().out
    bad = tmp_path / "bad.log"
    with pytest.raises(ValueError, match="--live: .*ADDR:PORT"):
        _core.deploy_policy(virtual_rig, 1.0, str(bad), lqr.command, status_every_s=0.0, live="127.0.0.1")
    code = cli_main(["deploy", "--rig", virtual_rig, "--seconds", "1", "--log", str(bad), "--status-every", "0", "--live", "nonsense"])
    assert code != 0
    err = capfd.readouterr()
    assert "--live" in err.err + err.out and "ADDR:PORT" in err.err + err.out
    assert not bad.exists()
