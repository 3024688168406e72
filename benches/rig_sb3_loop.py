"""60 s at 200 Hz against the virtual rig on loopback with a stable-baselines3
policy in the Rust loop: period error, command latency, missed deadlines.

Each cycle runs the SB3 model's `predict` (the cost being measured). So that
the run lasts the full minute whatever the policy's skill, the command sent
is the report's LQR's; pass --sb3-commands to send the model's own.

    .venv/bin/python benches/rig_sb3_loop.py [--model out/policy.zip] [--seconds 60]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from cartpend import _core
from cartpend.benchmark import _load_model
from cartpend.cli import main as cli_main
from cartpend.cli._forward import find_tool


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default=None, help="SB3 model zip (default: train a small PPO first)")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--sb3-commands", action="store_true", help="send the model's commands instead of LQR's")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    model_path = a.model
    if model_path is None:
        model_path = str(tmp / "ppo.zip")
        cli_main(["train", "--steps", "2048", "--n-envs", "4", "--out", model_path, "--eval-seeds", "1", "--eval-seconds", "1", "--quiet"])
    model = _load_model(model_path)
    lqr = _core.Controller("lqr-current-deadzone")

    def policy(obs):
        act, _ = model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return float(np.clip(act.reshape(-1)[0], -1, 1)) * 12.0 if a.sb3_commands else lqr.command(obs)

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rig = subprocess.Popen([find_tool("cartpend-rig"), "virtual-rig", "--udp", f"127.0.0.1:{port}", "--episodes", "1"], stdout=subprocess.DEVNULL)
    time.sleep(0.3)
    try:
        rep = _core.deploy_policy(f"udp://127.0.0.1:{port}", a.seconds, str(tmp / "run.log"), policy, name="sb3-in-loop",
                                  status_every_s=0.0, max_misses=10**9, sensor_timeout_periods=20)
    finally:
        rig.wait(timeout=10)
    pe, cl = rep["period_error_us"], rep["command_latency_us"]
    print(f"{rep['reason']}; cycles {rep['cycles']}, log records {rep['log_records']}")
    print(f"period error   p50 {pe['p50']:.1f} us  p99 {pe['p99']:.1f} us  max {pe['max']:.1f} us")
    print(f"command latency p50 {cl['p50']:.1f} us  p99 {cl['p99']:.1f} us  max {cl['max']:.1f} us")
    print(f"missed deadlines {rep['deadline_misses']}  (target: p99 period error <= 100 us, none missed)")


if __name__ == "__main__":
    main()
