"""`cartpend train`: train a stable-baselines3 policy from a recipe, keep the best, compare with LQR."""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import time
from pathlib import Path

from cartpend import extras

NAME = "train"
HELP = "train PPO or SAC on a cartpend task from its recipe; save model, statistics, best checkpoint; compare with LQR"
DESCRIPTION = (
    "Train a stable-baselines3 policy on the Rust-batched vector environment. Hyperparameters come from "
    "the package's recipe for the task and algorithm (cartpend/hyperparams/ALGO.yml; --show-recipe prints it), "
    "with --set key=value overrides. Writes MODEL.zip, MODEL.json and MODEL.vecnormalize.pkl (the bundle "
    "that cartpend bench / eval / deploy read), and MODEL.best.* (the best model of the evaluation "
    "callback). The evaluation protocol (cartpend.evaluate) runs during training and at the end, beside "
    "the report's LQR in the same runs."
)

TASKS = ("balance", "track", "swingup")
OBSERVATIONS = ("measured", "state", "history", "estimate")


def add_arguments(p) -> None:
    p.add_argument("--algo", choices=["ppo", "sac", "tqc"], default="ppo", help="algorithm (default: ppo)")
    p.add_argument("--task", choices=TASKS, default="balance", help="task (default: balance)")
    p.add_argument("--recipe", default="default", help="the task's recipe by name: default (PPO: the fast, "
                   "many-env recipe for Balance and Track; SwingUp's classic one with early stopping), or "
                   "another the recipe file names, e.g. classic (PPO: the 16-env recipe before 2026-12-24, "
                   "Track's before 2026-12-25); an unknown name lists the task's recipes")
    p.add_argument("--actuation", choices=["current", "voltage"], default="current", help="drive mode (default: current)")
    p.add_argument("--profile", default=None, help="rig profile to train on: built-in name or TOML path, e.g. one written by `cartpend sysid` (default: report-rig)")
    p.add_argument("--randomize", action="store_true", help="domain randomization: the profile's [randomize] ranges, or hyperparams/randomize.yml when it has none; the recipe's `randomized` values apply")
    p.add_argument("--observation", choices=OBSERVATIONS, default=None, help="observation option (default: the recipe's)")
    p.add_argument("--history-length", type=int, default=None, help="readings and commands in a history observation (default: the recipe's)")
    p.add_argument("--steps", type=int, default=None, help="training env-steps (default: the recipe's n_timesteps)")
    p.add_argument("--n-envs", type=int, default=None, help="parallel environments (default: the recipe's n_envs)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a recipe value, e.g. --set learning_rate=3e-4 (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    p.add_argument("--out", default="out/policy.zip", help="model path (default: out/policy.zip)")
    p.add_argument("--eval-starts", type=int, default=20, help="random starts of the final evaluation (default: 20)")
    p.add_argument("--eval-seeds", type=int, dest="eval_starts", help=argparse.SUPPRESS)  # the old name of --eval-starts
    p.add_argument("--eval-seconds", type=float, default=None, help="length of each final evaluation run, s (default: the task's protocol)")
    p.add_argument("--threads", type=int, default=os.cpu_count() or 1,
                   help=f"torch threads for the updates (default: every core, here {os.cpu_count()}); recorded in "
                        "MODEL.json, since a model is reproduced bit for bit only at the same count")
    p.add_argument("--show-recipe", action="store_true", help="print the recipe (with overrides) and exit")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _check_args(args) -> None:
    if args.steps is not None and args.steps < 1:
        raise ValueError(f"--steps: must be >= 1, got {args.steps}")
    if args.n_envs is not None and args.n_envs < 1:
        raise ValueError(f"--n-envs: must be >= 1, got {args.n_envs}")
    if args.eval_starts < 1:
        raise ValueError(f"--eval-starts: must be >= 1, got {args.eval_starts}")
    if args.eval_seconds is not None and not (math.isfinite(args.eval_seconds) and 0 < args.eval_seconds <= 3600):
        raise ValueError(f"--eval-seconds: must be in (0, 3600] s, got {args.eval_seconds}")
    if args.history_length is not None and args.history_length < 1:
        raise ValueError(f"--history-length: must be >= 1, got {args.history_length}")
    if not 1 <= args.threads <= 64:
        raise ValueError(f"--threads: must be in [1, 64], got {args.threads}")
    if args.seed < 0:
        raise ValueError(f"--seed: must be >= 0, got {args.seed}")


def _overrides(args) -> list:
    from cartpend.recipes import parse_override  # inside, as below: recipes and training need the [sb3] extra

    out = [parse_override(s) for s in args.set]
    if args.observation is not None:
        out.append(("env_kwargs.observation", args.observation))
    if args.history_length is not None:
        out.append(("env_kwargs.history_length", args.history_length))
    if args.steps is not None:
        out.append(("n_timesteps", args.steps))
    if args.n_envs is not None:
        out.append(("n_envs", args.n_envs))
    return out


def run(args) -> int:
    _check_args(args)
    extras.require("sb3", "cartpend train")
    from cartpend import recipes

    recipe = recipes.load(args.algo, args.task, _overrides(args), actuation=args.actuation, randomized=args.randomize,
                          name=args.recipe)
    if args.show_recipe:
        import yaml

        key = f"{args.algo}/{args.task}" + ("" if args.recipe == "default" else f"@{args.recipe}") + f"/{args.actuation}"
        print(yaml.safe_dump({key: recipe.record}, sort_keys=False), end="")
        return 0
    from cartpend.training import TrainSpec, train

    spec = TrainSpec(
        recipe=recipe,
        actuation=args.actuation,
        profile=args.profile,
        randomize=args.randomize,
        seed=args.seed,
        out=Path(args.out),
        threads=args.threads,
        progress=not args.quiet,
        final_starts=args.eval_starts,
        final_seconds=args.eval_seconds,
        command="cartpend train " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == ["train"] else None,
    )
    t0 = time.time()
    result = train(spec)
    print(result.report, end="")
    t = result.time_s
    if t:
        print(f"time: env {t['env']:.1f} s, policy forward {t['policy']:.1f} s, rest of the rollout "
              f"{t['rollout_other']:.1f} s, updates {t['update']:.1f} s, selection evaluations {t['evaluation']:.1f} s "
              f"(wall {t['wall']:.1f} s)")
    print(f"\nsaved {', '.join(str(p) for p in result.paths)} ({time.time() - t0:.0f} s)")
    return 0
