"""`cartpend sweep`: train rows of the learning table over several seeds, report them as statistics."""

from __future__ import annotations

import shlex
from pathlib import Path

NAME = "sweep"
HELP = "train learning-table rows with several training seeds (locally or on Ray); IQM, intervals, worst seed, profiles"
DESCRIPTION = (
    "Train each named row of the learning table (a task, drive and algorithm with its default recipe) with "
    "--seeds training seeds, each one `cartpend train` command, evaluate every final model under its task's "
    "protocol beside the designed controller, and write OUT/results.json, OUT/table.md (success over seeds x "
    "starts, IQM over seeds with rliable's bootstrap 95 %% intervals, the worst seed) and OUT/profiles.png "
    "(performance profiles). --backend ray runs the trainings as Ray tasks: a local Ray with --workers "
    "workers, or the cluster at --ray-address."
)


def add_arguments(p) -> None:
    from cartpend.sweep import BACKENDS, ROWS

    p.add_argument("--rows", default="balance-current-ppo",
                   help=f"comma-separated rows (default: balance-current-ppo; 'all' for every one): {', '.join(ROWS)}")
    p.add_argument("--seeds", type=int, default=5, help="training seeds per row (default: 5)")
    p.add_argument("--first-seed", type=int, default=0, help="the first training seed (default: 0)")
    p.add_argument("--backend", choices=BACKENDS, default="local", help="where the trainings run (default: local, one after another)")
    p.add_argument("--ray-address", default=None, help="join the Ray cluster at HOST:PORT (or 'auto'); default: start a local Ray")
    p.add_argument("--workers", type=int, default=2, help="local Ray workers, trainings at once (default: 2)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="recipe override for every training (repeatable)")
    p.add_argument("--train-args", default="", help="more `cartpend train` arguments for every training, quoted, e.g. \"--eval-starts 4\"")
    p.add_argument("--out", default="out/sweep", help="output folder (default: out/sweep)")
    p.add_argument("--report-only", action="store_true",
                   help="train nothing: rebuild the table, results and profiles from the bundles already in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    from cartpend import sweep

    rows = list(sweep.ROWS) if args.rows == "all" else [r for r in args.rows.split(",") if r]
    spec = sweep.SweepSpec(rows=rows, seeds=args.seeds, first_seed=args.first_seed, out=Path(args.out),
                           backend=args.backend, ray_address=args.ray_address, workers=args.workers,
                           overrides=list(args.set), train_extra=shlex.split(args.train_args),
                           progress=not args.quiet, train=not args.report_only)
    results = sweep.run(spec)
    print((spec.out / "table.md").read_text(), end="")
    failed = sum(len(r["failed_seeds"]) for r in results["rows"].values())
    print(f"\nwrote {spec.out / 'results.json'}, {spec.out / 'table.md'}, {spec.out / 'profiles.png'}"
          + (f"; {failed} training(s) failed, see their train.log" if failed else ""))
    return 1 if failed else 0
