"""The learning table of docs/baselines.md: every row trained with several seeds, reported as statistics.

    .venv/bin/python benches/rl_baselines.py                       # every row, 5 seeds (about 1.5 h here)
    .venv/bin/python benches/rl_baselines.py --rows balance-current-ppo,balance-voltage-ppo
    .venv/bin/python benches/rl_baselines.py --rows balance-current-ppo --seeds 3 --steps-scale 2
    .venv/bin/python benches/rl_baselines.py --backend ray --ray-address HEAD:6379

It is `cartpend sweep` (cartpend.sweep) over the table's rows, plus the
figures a benchmark owes its reader: env-steps per second of each training,
wall time per seed, success with its interval, and the machine's load
average beside them (the figures depend on the machine and on what else runs
on it). `--steps-scale` trains every row at a multiple of its recipe's steps:
the stability check (the final model meets its row at 1x, 2x and 4x).
It writes OUT/results.json, OUT/table.md and OUT/profiles.png.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from cartpend import recipes, sweep


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} on {os.cpu_count()} cores"


def _steps_override(row: str, scale: float) -> list[str]:
    r = sweep.ROWS[row]
    base = recipes.load(r.algo, r.task, actuation=r.actuation, randomized=r.randomize, name=r.recipe).n_timesteps
    return [f"n_timesteps={int(round(base * scale))}"]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rows", default="all", help=f"comma-separated rows (default: all): {', '.join(sweep.ROWS)}")
    p.add_argument("--seeds", type=int, default=5, help="training seeds per row (default: 5)")
    p.add_argument("--first-seed", type=int, default=0, help="first training seed (default: 0)")
    p.add_argument("--steps-scale", type=float, default=1.0, help="train at this multiple of each recipe's steps (default: 1)")
    p.add_argument("--backend", choices=sweep.BACKENDS, default="local")
    p.add_argument("--ray-address", default=None)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="out/rl-baselines", help="output folder (default: out/rl-baselines)")
    p.add_argument("--report-only", action="store_true",
                   help="train nothing: rebuild the table from the bundles already in --out")
    args = p.parse_args(argv)
    rows = list(sweep.ROWS) if args.rows == "all" else [r for r in args.rows.split(",") if r]
    if not (args.steps_scale > 0 and args.steps_scale <= 100):
        p.error(f"--steps-scale: must be in (0, 100], got {args.steps_scale}")
    bad = [r for r in rows if r not in sweep.ROWS]
    if bad:
        p.error(f"--rows: unknown row {bad[0]!r}; rows: {', '.join(sweep.ROWS)}")
    start_load = _load()
    print(f"start: {start_load}", flush=True)
    t0 = time.time()
    scaled = {r: _steps_override(r, args.steps_scale) for r in rows} if args.steps_scale != 1.0 else {}
    spec = sweep.SweepSpec(rows=rows, seeds=args.seeds, first_seed=args.first_seed, out=Path(args.out),
                           backend=args.backend, ray_address=args.ray_address, workers=args.workers,
                           row_overrides=scaled, train=not args.report_only,
                           command="python benches/rl_baselines.py " + " ".join(
                               a for a in (argv if argv is not None else sys.argv[1:]) if a != "--report-only"))
    res = sweep.run(spec)
    for row, r in res["rows"].items():
        sps = [s["steps_per_s"] for s in r["per_seed"] if s.get("steps_per_s")]
        print(f"{row}: {r['successes']}/{r['runs']} success [{r['ci95'][0]:.2f}, {r['ci95'][1]:.2f}], "
              f"wall per seed {', '.join(f'{w:.0f}' for w in r['wall_s'])} s, "
              f"env-steps/s {', '.join(f'{v:.0f}' for v in sps)}", flush=True)
    print((Path(args.out) / "table.md").read_text())
    print(f"done in {time.time() - t0:.0f} s; start {start_load}; end: {_load()}; wrote {args.out}/table.md, "
          f"{args.out}/profiles.png, {args.out}/results.json")
    return 0


if __name__ == "__main__":
    sys.exit(main())
