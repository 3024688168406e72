"""The rig adapter's timing: --seconds (60) at 200 Hz against the virtual
rig on loopback with a stable-baselines3 policy in the loop, three ways,
read against a peer measured in the same run:

* peer: a bare 200 Hz loop with the loop's own waits and no I/O, no
  policy: what this machine's scheduler allows at all;
* rust-mlp: the model exported (`cartpend export`) and evaluated in Rust
  by the 200 Hz loop, no Python in it (`cartpend deploy --policy model.zip`);
* python: the Rust 200 Hz loop calls the SB3 model's `predict` (behind
  its normalisation) each cycle (`cartpend deploy --python-policy`);
* RigEnv: Python steps `cartpend.RigEnv` and calls `predict` between steps.

For each: p50, p99 and max period error, command latency (wake-up to
command sent, policy included), cycles later than 100 us, missed
deadlines; then the in-loop policy latency of the Rust MLP beside the
Python path's, and their ratio, and the Rust MLP's own call time (timed in
Rust, no I/O). Targets: policy latency p99 <= 50 us (issue 10); p99 period
error <= 100 us, no missed deadline. So that the runs last the full time
whatever the policy's skill, the command sent is the report's LQR's (the
policy still runs every cycle); --sb3-commands sends the model's own.

    .venv/bin/python benches/rig_sb3_loop.py [--model out/policy.zip] [--seconds 60]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import cartpend
from cartpend import _core
from cartpend.cli._forward import find_tool
from cartpend.cli.deploy import loop_ready_model
from cartpend.policies import PythonPolicy, export_policy

AMP_LIMIT_A = 12.0


@contextmanager
def virtual_rig():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rig = subprocess.Popen([find_tool("cartpend-rig"), "virtual-rig", "--udp", f"127.0.0.1:{port}", "--episodes", "1",
                            "--initial", "0,0,0.05,0"], stdout=subprocess.PIPE, text=True)
    rig.stdout.readline()  # "virtual rig on udp://...": it listens
    try:
        yield f"udp://127.0.0.1:{port}"
    finally:
        rig.wait(timeout=10)


LQR = "lqr-current-deadzone"


def untrained_bundle(tmp: Path) -> str:
    """A PPO bundle of the default recipe's shape (MlpPolicy 64x64 tanh, VecNormalize), untrained:
    the latency does not depend on the weights."""
    import gymnasium as gym
    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from cartpend import policies as bundle

    venv = VecNormalize(DummyVecEnv([lambda: gym.make("cartpend/Balance-v0")]))
    model = sb3.PPO("MlpPolicy", venv, device="cpu", policy_kwargs={"net_arch": [64, 64]})
    meta = {"algo": "ppo", "env_id": "cartpend/Balance-v0", "task": "balance", "actuation": "current", "env_kwargs": {}}
    return str(bundle.save(model, tmp / "ppo.zip", meta, venv))


def in_loop(policy, name: str, url: str, seconds: float, tmp: Path, sb3_commands: bool) -> dict:
    """`policy` (a Python callable or an exported `_core.MlpPolicy`) called by the Rust loop every cycle."""
    return _core.deploy_policy(url, seconds, str(tmp / f"{name}.log"), policy, name=name, status_every_s=0.0,
                               max_misses=100_000, sensor_timeout_periods=20,
                               send_controller=None if sb3_commands else LQR)


def rig_env(pol, lqr, url: str, seconds: float, tmp: Path, sb3_commands: bool) -> dict:
    env = cartpend.RigEnv(url, "balance", log_dir=str(tmp / "rigenv"), startup="none", episode_length_s=seconds,
                          max_misses=100_000, sensor_timeout_periods=20, verbose=False)
    obs, _ = env.reset()
    while True:
        act = pol.predict(obs)
        if not sb3_commands:
            act = np.array([lqr.command([float(v) for v in obs[:4]]) / AMP_LIMIT_A], dtype=np.float32)
        obs, _, term, trunc, info = env.step(act)
        if term or trunc:
            env.close()
            return info["rig_stop"]


def line(name: str, pe: dict, cl: dict | None, misses: int | None) -> str:
    share = pe["over_100us"] / max(pe["n"], 1)
    s = f"{name:9s} period error p50 {pe['p50']:8.1f}  p99 {pe['p99']:8.1f}  max {pe['max']:8.1f} us  late >100 us {100 * share:5.2f} %"
    if cl is not None:
        s += f" | latency p50 {cl['p50']:7.1f}  p99 {cl['p99']:8.1f}  max {cl['max']:8.1f} us | missed {misses}"
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=None, help="SB3 model zip (default: an untrained PPO of the default recipe's shape)")
    ap.add_argument("--seconds", type=float, default=60.0, help="length of each of the four runs, s (default: 60)")
    ap.add_argument("--sb3-commands", action="store_true", help="send the model's commands instead of LQR's")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    model_path = a.model
    if model_path is None:
        model_path = untrained_bundle(tmp)
    pol = loop_ready_model(model_path)  # as `cartpend deploy --python-policy` prepares it: one torch thread, warmed up
    python_policy = PythonPolicy(pol)
    mlp = _core.MlpPolicy(str(export_policy(model_path, tmp / "policy.json")))
    lqr = _core.Controller(LQR)

    print(f"{a.seconds:.0f} s at 200 Hz each; virtual rig on loopback; the policy runs every cycle")
    peer = _core.timer_probe(a.seconds)
    print(line("peer", peer, None, None), flush=True)
    reps = {}
    for name, p in (("rust-mlp", mlp), ("python", python_policy)):
        with virtual_rig() as url:
            reps[name] = rep = in_loop(p, name, url, a.seconds, tmp, a.sb3_commands)
        print(line(name, rep["period_error_us"], rep["command_latency_us"], rep["deadline_misses"]), f"({rep['reason']})", flush=True)
    with virtual_rig() as url:
        reps["RigEnv"] = env_rep = rig_env(pol, lqr, url, a.seconds, tmp, a.sb3_commands)
    print(line("RigEnv", env_rep["period_error_us"], env_rep["command_latency_us"], env_rep["deadline_misses"]), f"({env_rep['reason']})")
    for name, r in reps.items():
        ratio = r["period_error_us"]["p99"] / max(peer["p99"], 1e-3)
        print(f"{name}: p99 period error / peer's = {ratio:.2f}")
    rust, py = reps["rust-mlp"]["command_latency_us"], reps["python"]["command_latency_us"]
    call = mlp.time_act(100_000)
    print(f"in-loop policy latency, same run: rust-mlp p50 {rust['p50']:.1f} p99 {rust['p99']:.1f} us; "
          f"python (SB3 predict) p50 {py['p50']:.1f} p99 {py['p99']:.1f} us; "
          f"ratio python/rust p50 {py['p50'] / max(rust['p50'], 1e-3):.1f}x, p99 {py['p99'] / max(rust['p99'], 1e-3):.1f}x")
    print(f"rust-mlp call alone (timed in Rust, n={call['n']}): p50 {call['p50']:.2f} p99 {call['p99']:.2f} max {call['max']:.1f} us")
    print(f"target: in-loop policy latency p99 <= 50 us (rust-mlp: {'met' if rust['p99'] <= 50 else 'NOT met'} here); "
          "p99 period error <= 100 us and no missed deadline; the peer bounds what any loop can reach here")


if __name__ == "__main__":
    main()
