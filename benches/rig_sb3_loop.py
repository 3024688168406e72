"""The rig adapter's timing: --seconds (60) at 200 Hz against the virtual
rig on loopback with a stable-baselines3 policy in the loop, two ways, read
against a peer measured in the same run:

* peer: a bare 200 Hz loop with the loop's own waits and no I/O, no
  policy: what this machine's scheduler allows at all;
* in-loop: the Rust 200 Hz loop calls the SB3 model's `predict` each
  cycle (`cartpend deploy --policy model.zip`);
* RigEnv: Python steps `cartpend.RigEnv` and calls `predict` between steps.

For each: p50, p99 and max period error, command latency, cycles later
than 100 us, missed deadlines. Target: p99 period error <= 100 us, no
missed deadline. So that the runs last the full time whatever the policy's
skill, the command sent is the report's LQR's (the SB3 `predict` still runs
every cycle); --sb3-commands sends the model's own.

    .venv/bin/python benches/rig_sb3_loop.py [--model out/policy.zip] [--seconds 60]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import cartpend
from cartpend import _core
from cartpend.cli import main as cli_main
from cartpend.cli._forward import find_tool
from cartpend.cli.deploy import loop_ready_model

AMP_LIMIT_A = 12.0


@contextmanager
def virtual_rig():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rig = subprocess.Popen([find_tool("cartpend-rig"), "virtual-rig", "--udp", f"127.0.0.1:{port}", "--episodes", "1",
                            "--initial", "0,0,0.05,0"], stdout=subprocess.DEVNULL)
    time.sleep(0.3)
    try:
        yield f"udp://127.0.0.1:{port}"
    finally:
        rig.wait(timeout=10)


def in_loop(model, lqr, url: str, seconds: float, tmp: Path, sb3_commands: bool) -> dict:
    def policy(obs):
        act, _ = model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return float(np.clip(act.reshape(-1)[0], -1, 1)) * AMP_LIMIT_A if sb3_commands else lqr.command(obs)

    return _core.deploy_policy(url, seconds, str(tmp / "in-loop.log"), policy, name="sb3-in-loop",
                               status_every_s=0.0, max_misses=10**9, sensor_timeout_periods=20)


def rig_env(model, lqr, url: str, seconds: float, tmp: Path, sb3_commands: bool) -> dict:
    env = cartpend.RigEnv(url, "balance", log_dir=str(tmp / "rigenv"), startup="none", episode_length_s=seconds,
                          max_misses=10**6, sensor_timeout_periods=20, verbose=False)
    obs, _ = env.reset()
    while True:
        act, _ = model.predict(obs, deterministic=True)
        if not sb3_commands:
            act = np.array([lqr.command([float(v) for v in obs[:4]]) / AMP_LIMIT_A], dtype=np.float32)
        obs, _, term, trunc, info = env.step(act)
        if term or trunc:
            env.close()
            return info["rig_stop"]


def line(name: str, pe: dict, cl: dict | None, misses: int | None) -> str:
    share = pe["over_100us"] / max(pe["n"], 1)
    s = f"{name:8s} period error p50 {pe['p50']:8.1f}  p99 {pe['p99']:8.1f}  max {pe['max']:8.1f} us  late >100 us {100 * share:5.2f} %"
    if cl is not None:
        s += f" | latency p50 {cl['p50']:7.1f}  p99 {cl['p99']:8.1f}  max {cl['max']:8.1f} us | missed {misses}"
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=None, help="SB3 model zip (default: train a small PPO first)")
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each of the three runs, s (default: 60)")
    ap.add_argument("--sb3-commands", action="store_true", help="send the model's commands instead of LQR's")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    model_path = a.model
    if model_path is None:
        model_path = str(tmp / "ppo.zip")
        cli_main(["train", "--steps", "2048", "--n-envs", "4", "--out", model_path, "--eval-seeds", "1", "--eval-seconds", "1", "--quiet"])
    model = loop_ready_model(model_path)  # as `cartpend deploy` prepares it: one torch thread, warmed up
    lqr = _core.Controller("lqr-current-deadzone")

    print(f"{a.seconds:.0f} s at 200 Hz each; virtual rig on loopback; SB3 predict every cycle")
    peer = _core.timer_probe(a.seconds)
    print(line("peer", peer, None, None), flush=True)
    with virtual_rig() as url:
        rep = in_loop(model, lqr, url, a.seconds, tmp, a.sb3_commands)
    print(line("in-loop", rep["period_error_us"], rep["command_latency_us"], rep["deadline_misses"]), f"({rep['reason']})", flush=True)
    with virtual_rig() as url:
        env_rep = rig_env(model, lqr, url, a.seconds, tmp, a.sb3_commands)
    print(line("RigEnv", env_rep["period_error_us"], env_rep["command_latency_us"], env_rep["deadline_misses"]), f"({env_rep['reason']})")
    for name, r in (("in-loop", rep), ("RigEnv", env_rep)):
        ratio = r["period_error_us"]["p99"] / max(peer["p99"], 1e-3)
        print(f"{name}: p99 period error / peer's = {ratio:.2f}")
    print("target: p99 period error <= 100 us and no missed deadline; the peer bounds what any loop can reach here")


if __name__ == "__main__":
    main()
