"""The learning baselines table: train each default recipe, evaluate it under the protocol beside the LQR.

    .venv/bin/python benches/rl_baselines.py [--only balance-current-ppo,...] [--out out/rl-baselines]

For every row of `MATRIX` this runs the default `cartpend train` command
(the recipe of cartpend/hyperparams, the seed shown), times it, evaluates
the *final* model and the best checkpoint under the published protocol
of its task (Balance: 20 random starts + the report's start, kicks, 30 s,
full default profile), with the task's designed controller in the same runs
(Balance: the report's LQR; Track: the tracking LQI), and writes `table.md` and
`results.json` to --out. docs/baselines.md quotes these tables. It is a
benchmark, not a test: its figures depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

#: name -> (task, actuation, algo, extra train arguments)
MATRIX = {
    "balance-current-ppo": ("balance", "current", "ppo", []),
    "balance-voltage-ppo": ("balance", "voltage", "ppo", []),
    "balance-current-sac": ("balance", "current", "sac", []),
    "balance-voltage-sac": ("balance", "voltage", "sac", []),
    "balance-current-ppo-estimate": ("balance", "current", "ppo", ["--observation", "estimate"]),
    "balance-current-ppo-randomized": ("balance", "current", "ppo", ["--randomize"]),
    "track-current-ppo": ("track", "current", "ppo", []),
    "track-voltage-ppo": ("track", "voltage", "ppo", []),
    "swingup-current-ppo": ("swingup", "current", "ppo", []),
}


def train_command(name: str, out: Path, seed: int) -> list[str]:
    task, act, algo, extra = MATRIX[name]
    return ["cartpend", "train", "--task", task, "--actuation", act, "--algo", algo, "--seed", str(seed),
            "--out", str(out / name / "policy.zip"), "--quiet", *extra]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", default="", help="comma-separated rows of the matrix (default: all): " + ", ".join(MATRIX))
    p.add_argument("--out", default="out/rl-baselines", help="output folder (default: out/rl-baselines)")
    p.add_argument("--seed", type=int, default=0, help="training seed (default: 0)")
    args = p.parse_args(argv)
    names = [n for n in args.only.split(",") if n] or list(MATRIX)
    bad = [n for n in names if n not in MATRIX]
    if bad:
        p.error(f"--only: unknown row {bad[0]!r}; rows: {', '.join(MATRIX)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bindir = Path(sys.executable).parent
    results = {}
    for name in names:
        cmd = train_command(name, out, args.seed)
        print("$ " + " ".join(shlex.quote(c) for c in cmd), flush=True)
        t0 = time.time()
        run = subprocess.run([str(bindir / cmd[0]), *cmd[1:]], capture_output=True, text=True)
        wall = time.time() - t0
        (out / name).mkdir(parents=True, exist_ok=True)
        (out / name / "train.log").write_text(run.stdout + run.stderr)
        if run.returncode != 0:
            print(run.stderr[-2000:], file=sys.stderr)
            results[name] = {"command": " ".join(cmd), "error": run.stderr[-500:]}
            continue
        print(run.stdout, flush=True)
        rows = {}
        for label, path in (("final", out / name / "policy.zip"), ("best", out / name / "policy.best.zip")):
            if path.exists():
                meta = json.loads(path.with_suffix(".json").read_text())
                rows[label] = meta["metrics"]["protocol"]
        results[name] = {"command": " ".join(cmd), "wall_time_s": round(wall, 1), "rows": rows, "report": run.stdout}
        (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "table.md").write_text("\n".join(f"### {n}\n\n`{r['command']}`\n\n{r.get('report', r.get('error'))}"
                                            for n, r in results.items()))
    print(f"wrote {out / 'table.md'} and {out / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
