"""`cartpend bench`: controllers x drives x model variants x seeds."""

from __future__ import annotations

from pathlib import Path

from cartpend import benchmark, extras
from cartpend._config import load_profile
from cartpend.policies import pretrained_paths

NAME = "bench"
HELP = "benchmark controllers and saved policies on the model variants; write tables and plots"
DESCRIPTION = (
    "Run the report's LQR variants (and any policies saved by `cartpend train`) from the report's "
    "initial condition (theta = 0.2 rad) on: the full default profile, the profile with each of its "
    "effects removed in turn (no-EFFECT), the ideal rigid body, report-identified, and with --robustness N "
    "held-out randomized profiles (random-K). Seed 0 starts at the report's 0.2 rad, seed k >= 1 at start k of "
    "the evaluation protocol's box (cartpend eval), so seeds differ in more than noise. Writes "
    "runs.csv, runs.json, table.md, responses_full.png and ablation.png to --out, and prints the table. "
    "A policy is a MODEL.zip (the [sb3] extra) or its exported POLICY.json (run by the Rust MLP: no torch); "
    "--pretrained runs the shipped policies' exported files, as the rig loop would. Plots need the [bench] extra."
)


def _list(text: str | None) -> list[str]:
    return [t for t in (text or "").split(",") if t]


def add_arguments(p) -> None:
    p.add_argument("--profile", default=None, help="base rig profile: built-in name or TOML path (default: report-rig)")
    p.add_argument("--actuation", default="current,voltage", help="drive modes, comma-separated (default: current,voltage)")
    p.add_argument("--controllers", default="", help="Rust controllers to run, comma-separated (default: all for each drive)")
    p.add_argument("--policy", action="append", default=[], metavar="MODEL.zip|POLICY.json", help="a saved policy to include (repeatable)")
    p.add_argument("--pretrained", action="store_true", help="include the Balance policies shipped with the package (their exported files in cartpend/pretrained/)")
    p.add_argument("--robustness", type=int, default=0, metavar="N", help="add N held-out randomized profiles (random-K variants, ranges of hyperparams/randomize.yml) (default: 0)")
    p.add_argument("--variants", default="", help="variants to run, comma-separated (default: all)")
    p.add_argument("--seeds", type=int, default=3, help="seeds per combination (default: 3)")
    p.add_argument("--seconds", type=float, default=30.0, help="length of each run, s (default: 30)")
    p.add_argument("--out", default="out/bench", help="output folder (default: out/bench)")
    p.add_argument("--backend", choices=["local", "ray"], default="local", help="local cores, or a Ray cluster (default: local)")
    p.add_argument("--workers", type=int, default=None, help="parallel workers (default: all cores)")
    p.add_argument("--no-plots", action="store_true", help="skip the plots")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args) -> int:
    if not 0 <= args.robustness <= 1000:
        raise ValueError(f"--robustness: must be in [0, 1000], got {args.robustness}")
    if args.seeds < 1:
        raise ValueError(f"--seeds: must be >= 1, got {args.seeds}")
    if not (0 < args.seconds <= 3600):
        raise ValueError(f"--seconds: must be in (0, 3600], got {args.seconds}")
    acts = _list(args.actuation)
    bad = [a for a in acts if a not in ("current", "voltage")]
    if bad or not acts:
        raise ValueError(f"--actuation: allowed current, voltage; got {args.actuation!r}")
    if not args.no_plots:
        extras.require("bench", "the benchmark's figures (or --no-plots)")
    if args.backend == "ray":
        extras.require("ray", "--backend ray")
    spec = benchmark.Spec(
        profile=load_profile(args.profile) if args.profile else None,
        actuations=acts,
        controllers=_list(args.controllers),
        policies=list(args.policy) + ([str(p) for p in pretrained_paths("balance", exported_files=True)] if args.pretrained else []),
        variants=_list(args.variants),
        seeds=list(range(args.seeds)),
        seconds=args.seconds,
        robustness=args.robustness,
    )
    results = benchmark.run(spec, backend=args.backend, workers=args.workers, progress=not args.quiet)
    out = Path(args.out)
    paths = benchmark.write_tables(results, out)
    if not args.no_plots:
        benchmark.plot_responses(results, out)
        benchmark.plot_ablation(results, out)
    print(paths["md"].read_text(), end="")
    print(f"\n{benchmark.TABLE_LEGEND}")
    print(f"\nwrote {', '.join(str(p) for p in paths.values())}" + ("" if args.no_plots else f", {out}/responses_full.png, {out}/ablation.png"))
    return 0
