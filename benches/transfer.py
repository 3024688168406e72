"""The transfer check: a trained policy on the virtual rig, on the rig it was trained for and on rigs that differ.

    .venv/bin/python benches/transfer.py POLICY.zip [POLICY.zip ...] [--seconds 30] [--out out/transfer]

For each rig of `RIGS` (the nominal report-rig, then rigs whose friction,
pivot damping or command delay differ from the training profile) and each
policy (and the report's LQR):

* **sim**: the simulator's prediction, `cartpend.evaluate` from the report's
  start (theta0 = 0.2 rad, no kicks) on that rig's profile;
* **rig**: the virtual rig with that rig's profile, the policy deployed with
  `cartpend deploy --policy` (exported to the Rust MLP, no Python in the
  loop), the log exported and its figures computed from the logged
  readings. By default the rig is `sim://` (the virtual rig in the deploy
  process, on the simulated clock: the same host loop, deterministic,
  whatever the machine's load); `--clock real` serves `cartpend
  virtual-rig` over loopback UDP in real time instead (needs a quiet
  machine: a run whose loop missed deadlines says so in its row).

A Track policy is judged on its task too: it runs from the report's start
with its reference, and the rows add the rms of x - x_ref (the virtual
rig's from the logged x and the reference at the logged time). SwingUp
policies are refused (the check starts near upright).

It writes `transfer.md` and `transfer.json`.
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: name -> (virtual-rig arguments, the same rig as an env profile overlay); sim:// takes the same as KEY=VALUE
RIGS = {
    "nominal": ([], {}),
    "friction+50%": (
        # breakaway first: a profile checks breakaway >= Coulomb at every single change
        ["--set", "effects.stiction.breakaway_n=8.57", "--set", "effects.coulomb.coulomb_n=7.935",
         "--set", "effects.viscous.rail_viscous_n_s_per_m=7.70"],
        {"effects": {"stiction": {"breakaway_n": 8.57}, "coulomb": {"coulomb_n": 7.935},
                     "viscous": {"rail_viscous_n_s_per_m": 7.70}}},
    ),
    "pivot-damping": (
        ["--on", "pivot_damping", "--set", "effects.pivot_damping.pivot_damping_n_m_s_per_rad=0.005"],
        {"effects": {"pivot_damping": {"on": True, "pivot_damping_n_m_s_per_rad": 0.005}}},
    ),
    "delay+1": (["--set", "effects.delay.command_delay_samples=2"], {"effects": {"delay": {"command_delay_samples": 2.0}}}),
}


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sim_url(rig_args: list[str]) -> str:
    """The `sim://` rig of virtual-rig arguments (`--set P=V` -> `set=P:V`, `--on E` -> `on=E`)."""
    parts, it = [], iter(rig_args)
    for flag in it:
        value = next(it)
        if flag == "--set":
            path, _, v = value.partition("=")
            parts.append(f"set={path}:{v}")
        elif flag == "--on":
            parts.append(f"on={value}")
        else:
            raise ValueError(f"{flag}: no sim:// equivalent")
    return "sim://?" + "&".join(parts)


def _deploy(bindir: Path, policy: str, rig: str, seconds: float, log: Path):
    return subprocess.run([str(bindir / "cartpend"), "deploy", "--policy", policy, "--rig", rig,
                           "--seconds", str(seconds), "--log", str(log), "--status-every", "0"],
                          capture_output=True, text=True, timeout=seconds + 600)


@functools.cache
def task_of(policy: str) -> str:
    """The task a policy was trained for ("balance" for the LQR); read once
    per policy, not once per rig run."""
    if policy == "lqr":
        return "balance"
    from cartpend.policies import read_meta

    task = read_meta(policy).get("task", "balance")
    if task not in ("balance", "track"):
        raise SystemExit(f"{policy}: task {task!r}; the transfer check starts near upright (Balance and Track policies only)")
    return task


@functools.cache
def x_ref_of(policy: str):
    """x_ref(t) of a Track policy's env, as the env and the Rust loop compute
    it; built once per policy (it makes an env)."""
    import gymnasium as gym

    import cartpend  # noqa: F401  (registers the envs)
    from cartpend.policies import load

    pol = load(policy)
    env = gym.make(pol.env_id, **pol.env_kwargs()).unwrapped
    spec = env.task.spec
    env.close()
    return np.vectorize(spec.x_ref)


def rig_run(bindir: Path, policy: str, rig_args: list[str], seconds: float, out: Path, clock: str) -> dict:
    """One deployment on a fresh virtual rig; figures from the exported log."""
    log = out.with_suffix(".log")
    if clock == "sim":
        dep = _deploy(bindir, policy, sim_url(rig_args), seconds, log)
    else:
        port = _free_port()
        vr = subprocess.Popen([str(bindir / "cartpend"), "virtual-rig", "--udp", f"127.0.0.1:{port}", "--episodes", "1",
                               "--idle-timeout", "30", *rig_args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            time.sleep(0.5)
            dep = _deploy(bindir, policy, f"udp://127.0.0.1:{port}", seconds, log)
        finally:
            vr.terminate()
            vr.wait(timeout=10)
    csv_path = out.with_suffix(".csv")
    subprocess.run([str(bindir / "cartpend"), "log", "export", str(log), "--csv", str(csv_path)],
                   capture_output=True, text=True, check=True)
    rows = list(csv.DictReader(open(csv_path)))
    t = np.array([float(r["t"]) for r in rows])
    x = np.array([float(r["x"]) for r in rows])
    th = np.array([float(r["theta"]) for r in rows])
    u = np.array([float(r["u_sent"]) for r in rows])
    misses = int(sum(int(r["deadline_missed"]) for r in rows))
    ok = dep.returncode == 0 and len(t) > 0 and t[-1] >= seconds - 0.05
    after = np.abs(x[t >= 10.0])
    track = None
    if ok and task_of(policy) == "track":
        track = float(np.sqrt(np.mean((x - x_ref_of(policy)(t)) ** 2)))
    return {"success": bool(ok), "rms_theta_rad": float(np.sqrt(np.mean(th**2))) if ok else None, "track_rms_m": track,
            "max_abs_x_after_10s_m": float(after.max()) if ok and len(after) else None,
            "rms_command": float(np.sqrt(np.mean(u**2))) if ok else None,
            "deadline_misses": misses, "deploy_rc": dep.returncode, "stop": dep.stdout.strip().splitlines()[-6:]}


def sim_run(policy: str, overlay: dict, seconds: float) -> dict:
    from cartpend import evaluate as ev

    protocol = ev.Protocol.for_task(task_of(policy), starts=0, kicks=(), seconds=seconds)
    profile = {"base": "report-rig", **overlay} if overlay else None
    row = ev.evaluate(policy, protocol, profile=profile, lqr=False)[0]
    return {"success": row.successes == row.runs, "rms_theta_rad": row.rms_theta_rad, "track_rms_m": row.track_rms_m,
            "max_abs_x_after_10s_m": row.max_abs_x_after_10s_m, "rms_command": row.rms_command}


def _cell(v) -> str:
    return "fell" if v is None else f"{v:.4f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("policies", nargs="+", help="MODEL.zip bundles (cartpend train)")
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--out", default="out/transfer")
    p.add_argument("--rigs", default=",".join(RIGS), help="comma-separated: " + ", ".join(RIGS))
    p.add_argument("--clock", choices=["sim", "real"], default="sim", help="sim:// on the simulated clock (default), or a real-time virtual rig over UDP")
    args = p.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bindir = Path(sys.executable).parent
    results = []
    for policy in [*args.policies, "lqr"]:
        for rig in args.rigs.split(","):
            rig_args, overlay = RIGS[rig]
            name = "lqr" if policy == "lqr" else (Path(policy).stem if Path(policy).stem != "policy" else Path(policy).parent.name)
            sim = sim_run(policy, overlay, args.seconds)
            real = rig_run(bindir, policy, rig_args, args.seconds, out / f"{name}-{rig}", args.clock)
            results.append({"policy": name, "task": task_of(policy), "rig": rig, "sim": sim, "virtual_rig": real})
            print(f"{name:24s} {rig:14s} sim {_cell(sim['rms_theta_rad'])}  rig {_cell(real['rms_theta_rad'])}"
                  f"  (misses {real['deadline_misses']})", flush=True)
    track = any(r["sim"]["track_rms_m"] is not None for r in results)
    cols = ["balanced", "rms theta rad", "max abs x >10 s m"] + (["rms x - x_ref m"] if track else [])
    keys = ["rms_theta_rad", "max_abs_x_after_10s_m"] + (["track_rms_m"] if track else [])
    head = ["policy", "rig"] + [f"sim: {c}" for c in cols] + [f"virtual rig: {c}" for c in cols] + ["deadline misses"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        s, v = r["sim"], r["virtual_rig"]
        cell = lambda d, k: "n/a" if k == "track_rms_m" and r["task"] != "track" else _cell(d[k])  # noqa: E731
        cells = [r["policy"], r["rig"], str(s["success"]), *(cell(s, k) for k in keys),
                 str(v["success"]), *(cell(v, k) for k in keys), str(v["deadline_misses"])]
        lines.append("| " + " | ".join(cells) + " |")
    (out / "transfer.md").write_text("\n".join(lines) + "\n")
    (out / "transfer.json").write_text(json.dumps(results, indent=2))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
