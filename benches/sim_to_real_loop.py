"""Sim-to-real, end to end, on the virtual rig (issue 12, item 7).

    .venv/bin/python benches/sim_to_real_loop.py [--case angle-offset] [--seed 0] [--clock sim]
        [--seconds 30] [--out out/sim2real] [--set PATH=VALUE --on EFFECT]

1. a virtual rig serves a rig whose profile differs from the nominal
   report-rig: one of `CASES` (default: a 0.02 rad angle offset, the
   potentiometer's zero off true vertical, which the nominal model does not
   have), or the `--set` / `--on` changes given. By default it is `sim://`
   (the virtual rig inside the deploy process, on the simulated clock:
   deterministic for a seed whatever the machine's load); `--clock real`
   serves `cartpend virtual-rig` over loopback UDP in real time instead;
2. `cartpend deploy` runs the report's LQR (lqr-current-deadzone) on it and
   logs the run; `cartpend log export` writes it as CSV;
3. `cartpend sysid fit` diagnoses the log against report-rig and writes
   DIR/profile.toml;
4. `cartpend bench --profile` predicts the same controller's closed-loop
   figures (rms theta, max |x| after 10 s, rms command) from the report's
   0.2 rad start on report-rig (before) and on the identified profile (after).

Prints the before / after table against what the virtual rig measured (from
its log: the measured x and theta, the command sent; the predictions are
taken from the simulated readings in the same way), with each prediction's
error, and writes it to DIR/table.md and DIR/table.json.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

BIN = Path(sys.executable).parent
CONTROLLER = "lqr-current-deadzone"
#: name -> (virtual-rig --set changes, --on effects): rigs that differ from report-rig in one way
CASES = {
    "angle-offset": (["effects.angle_offset.angle_offset_rad=0.02"], ["angle_offset"]),
    # breakaway first: a profile checks breakaway >= Coulomb at every single change
    "friction+50%": (["effects.stiction.breakaway_n=8.57", "effects.coulomb.coulomb_n=7.935",
                      "effects.viscous.rail_viscous_n_s_per_m=7.70"], []),
    "delay+1": (["effects.delay.command_delay_samples=2"], []),
    # report-rig has no dead zone in current mode: a 0.5 A one the LQR does not compensate
    "dead-zone-0.5a": (["effects.dead_zone.dead_zone_current_a=0.5"], []),
}
FIGURES = (("rms_theta_rad", "rms theta, rad"), ("max_abs_x_after_10s_m", "max |x| after 10 s, m"), ("rms_command", "rms command, A"))


def run(*args: str) -> None:
    print("$", " ".join(args), flush=True)
    subprocess.run(args, check=True)


def figures_of(t, x, th, u) -> dict:
    """rms theta, max |x| after 10 s, rms command, from measured signals: the
    figures a rig's user can take from its log (the rig has no true state;
    with an angle offset the measured angle is not the true one)."""
    t, x, th, u = (np.asarray(a, float) for a in (t, x, th, u))
    late = t - t[0] >= 10.0
    return {"rms_theta_rad": float(np.sqrt(np.mean(th**2))), "max_abs_x_after_10s_m": float(np.max(np.abs(x[late]))),
            "rms_command": float(np.sqrt(np.mean(u**2))), "seconds": float(t[-1] - t[0])}


def measured(csv_path: Path) -> dict:
    """The virtual rig's figures, from its log."""
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    return figures_of(*([float(r[k]) for r in rows] for k in ("t", "x", "theta", "u")))


def predicted(profile: str, seconds: float, out: Path) -> dict:
    """The simulator's prediction on `profile`: `cartpend bench --profile`
    (its table, of the true state, is written to `out`), and the same run's
    figures from the simulated *readings*, as the rig's are taken."""
    run(str(BIN / "cartpend"), "bench", "--profile", profile, "--actuation", "current", "--controllers", CONTROLLER,
        "--variants", "full", "--seeds", "1", "--seconds", f"{seconds:g}", "--no-plots", "--quiet", "--out", str(out))
    from cartpend import _core

    base = _core.Profile.load(profile)
    _, t, _, obs, u = _core.run_job(CONTROLLER, "current", "full", 0, seconds, [0.0, 0.0, 0.2, 0.0], [], base)
    return figures_of(t, obs[:, 0], obs[:, 2], u)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="run length, s")
    ap.add_argument("--out", type=Path, default=Path("out/sim2real"))
    ap.add_argument("--port", type=int, default=9137, help="UDP port of the real-clock rig")
    ap.add_argument("--case", choices=sorted(CASES), default="angle-offset", help="how the virtual rig differs from report-rig")
    ap.add_argument("--seed", type=int, default=0, help="the virtual rig's noise seed (sim clock)")
    ap.add_argument("--clock", choices=["sim", "real"], default="sim",
                    help="sim:// on the simulated clock (default), or cartpend virtual-rig over UDP in real time")
    ap.add_argument("--set", action="append", default=None, help="virtual rig profile change, PATH=VALUE (repeatable; replaces --case)")
    ap.add_argument("--on", action="append", default=None, help="effect switched on in the virtual rig (repeatable; with --set)")
    args = ap.parse_args()
    sets, ons = (args.set, args.on or []) if args.set or args.on else CASES[args.case]
    out = args.out
    out.mkdir(parents=True, exist_ok=True)

    deploy = [str(BIN / "cartpend"), "deploy", "--policy", CONTROLLER, "--seconds", f"{args.seconds:g}",
              "--log", str(out / "run.log"), "--status-every", "0"]
    if args.clock == "sim":
        url = "sim://?" + "&".join([f"set={p}:{v}" for p, _, v in (s.partition("=") for s in sets)] + [f"on={e}" for e in ons]
                                   + [f"seed={args.seed}"])
        run(*deploy, "--rig", url)
    else:
        rig_cmd = [str(BIN / "cartpend"), "virtual-rig", "--udp", f"127.0.0.1:{args.port}", "--episodes", "1", "--idle-timeout", "30"]
        for s in sets:
            rig_cmd += ["--set", s]
        for e in ons:
            rig_cmd += ["--on", e]
        print("$", " ".join(rig_cmd), flush=True)
        rig = subprocess.Popen(rig_cmd)
        time.sleep(1.0)
        try:
            run(*deploy, "--rig", f"udp://127.0.0.1:{args.port}")
        finally:
            rig.wait(timeout=60)
    run(str(BIN / "cartpend"), "log", "export", str(out / "run.log"), "--csv", str(out / "run.csv"))
    run(str(BIN / "cartpend"), "sysid", "fit", "--data", str(out / "run.csv"), "--model", "report-rig", "--out", str(out / "sysid"), "--quiet")

    rig_fig = measured(out / "run.csv")
    before = predicted("report-rig", rig_fig["seconds"], out / "bench-before")
    after = predicted(str(out / "sysid" / "profile.toml"), rig_fig["seconds"], out / "bench-after")
    named = json.loads((out / "sysid" / "summary.json").read_text()).get("named_effects")

    changes = ", ".join(sets + [f"{e} on" for e in ons])
    lines = [f"Virtual rig ({args.clock} clock, seed {args.seed}): report-rig with {changes}; {CONTROLLER}, "
             f"{rig_fig['seconds']:.1f} s from 0.2 rad.",
             f"sysid named: {named}", "",
             "| figure | virtual rig | predicted, report-rig | error | predicted, identified | error |", "|---|---|---|---|---|---|"]
    for k, label in FIGURES:
        m, b, a = rig_fig[k], before[k], after[k]
        lines.append(f"| {label} | {m:.4f} | {b:.4f} | {100 * (b - m) / m:+.1f} % | {a:.4f} | {100 * (a - m) / m:+.1f} % |")
    lines += ["", "Figures from measured signals (x, theta as read, the command sent), the simulator's from its readings."]
    table = "\n".join(lines)
    print("\n" + table)
    (out / "table.md").write_text(table + "\n")
    (out / "table.json").write_text(json.dumps({"changes": sets, "on": ons, "clock": args.clock, "seed": args.seed,
                                                "named": named, "rig": rig_fig, "before": before, "after": after}, indent=2))


if __name__ == "__main__":
    main()
