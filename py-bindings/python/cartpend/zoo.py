"""The project's training recipes in rl-zoo3's hyperparameter format.

rl-zoo3 trains on the registered envs as they are (`python -m rl_zoo3.train --algo ppo
--env cartpend/Balance-v0 --gym-packages cartpend`), but with its own defaults; this
module writes the recipe `cartpend train` uses (`hyperparams/ALGO.yml`) as an rl-zoo3
`-conf` file, so that both train the same thing:

    python -m cartpend.zoo ppo balance zoo.yml
    python -m rl_zoo3.train --algo ppo --env cartpend/Balance-v0 --gym-packages cartpend -conf zoo.yml

What rl-zoo3 has no word for is left out, and said so in the file: the evaluation
callback (`eval`: rl-zoo3 has its own, `--eval-freq`), `stagger_starts`, and a
KL-adaptive learning rate (`{adaptive: X, ...}`, cartpend.adaptive_rate), which becomes
the constant X. The drive's `by_actuation` values are merged in (`actuation`), and the
env gets `actuation` as a keyword.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from cartpend import recipes

#: task -> the registered env it trains on
ENV_IDS = {"balance": "cartpend/Balance-v0", "track": "cartpend/Track-v0", "swingup": "cartpend/SwingUp-v0"}
#: recipe keys rl-zoo3 has no word for
LEFT_OUT = ("eval", "stagger_starts", "randomized")


def hyperparams(algo: str, task: str, recipe: str = recipes.DEFAULT_RECIPE, actuation: str = "current") -> dict:
    """`{env_id: rl-zoo3 hyperparameters}` of the recipe `recipe` of `task` for `algo`."""
    if task not in ENV_IDS:
        raise ValueError(f"task: allowed {', '.join(ENV_IDS)}; got {task!r}")
    d = recipes.for_actuation(algo, task, recipes.raw(algo, task, recipe), actuation)
    for k in LEFT_OUT:
        d.pop(k, None)
    rate = d.get("learning_rate")
    if isinstance(rate, dict):
        d["learning_rate"] = float(rate["adaptive"])
    d["env_kwargs"] = {**d.get("env_kwargs", {}), "actuation": actuation}
    return {ENV_IDS[task]: d}


def write(path: Path, algo: str, task: str, recipe: str = recipes.DEFAULT_RECIPE, actuation: str = "current") -> Path:
    """Writes `hyperparams(...)` to `path` as YAML (an rl-zoo3 `-conf` file)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise ValueError(f"out: directory {path.parent} does not exist")
    head = (f"# cartpend's {algo} recipe {recipe!r} for {task} ({actuation} drive), for rl-zoo3 (`python -m cartpend.zoo`).\n"
            f"# Left out (rl-zoo3 has no word for them): {', '.join(LEFT_OUT)}; a KL-adaptive rate is its start value.\n")
    path.write_text(head + yaml.safe_dump(hyperparams(algo, task, recipe, actuation), sort_keys=False))
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m cartpend.zoo", description="Write a cartpend recipe as an rl-zoo3 -conf file.")
    p.add_argument("algo", help="ppo, sac, ...")
    p.add_argument("task", choices=sorted(ENV_IDS))
    p.add_argument("out", type=Path, help="the YAML file to write")
    p.add_argument("--recipe", default=recipes.DEFAULT_RECIPE, help="a named recipe (default: the task's own)")
    p.add_argument("--actuation", choices=recipes.ACTUATIONS, default="current")
    a = p.parse_args(argv)
    try:
        print(write(a.out, a.algo, a.task, a.recipe, a.actuation))
    except ValueError as e:
        print(f"cartpend.zoo: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
