"""Training recipes: per task x algorithm hyperparameters from `hyperparams/ALGO.yml`.

The files are the readable record of what `cartpend train` does by default
(rl-zoo3's `hyperparams/*.yml` are the model). `load(algo, task, overrides)`
returns a `Recipe`: the algorithm's constructor keywords, apart from what
`cartpend train` itself consumes (`n_envs`, `n_timesteps`, `normalize`,
`env_kwargs`, `eval`). An unknown key, in a file or an override, is an error
naming it and the allowed keys.

A task's recipe may hold a `by_actuation` mapping: values for one drive
(`current` or `voltage`) that replace the task's own when training on that
drive, merged key by key into nested mappings (`env_kwargs`, `eval`,
`policy_kwargs`). The two drives are different control problems (the
voltage drive's command sets a speed against the back-EMF, the current
drive's a force), and one set of values need not suit both.

A task's recipe may also hold a `randomized` mapping: values that replace
the task's own when training with `--randomize` (after `by_actuation`, by
the same merge). Domain randomization changes what a good observation is:
the `estimate` observer runs on the nominal model, so on a drawn rig it is
wrong in a way the policy cannot see, while a history of readings and
commands lets the policy infer the rig it is on. `--set` overrides apply
after both.

A task may have named recipes besides its default: the key `TASK@NAME`
holds a whole recipe of its own (`cartpend train --recipe NAME`). PPO's
default recipes are the fast ones (a thousand envs, short rollouts, a
KL-adaptive rate: a Balance policy in about a minute); `@classic` keeps the
16-env recipes they replaced.

A learning rate is a number, `lin_X` (a linear decay from X to 0, as
rl-zoo3's) or, for PPO, a mapping `{adaptive: X, desired_kl: K}`: a rate
that follows the KL of each update (`cartpend.adaptive_rate`).
"""

from __future__ import annotations

import copy
import inspect
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cartpend.adaptive_rate import AdaptiveRate
from cartpend.policies import algo_class

HERE = Path(__file__).parent / "hyperparams"
#: Keys `cartpend train` consumes itself (the rest go to the algorithm).
OWN_KEYS = {
    "n_envs": "parallel environments",
    "n_timesteps": "training env-steps",
    "normalize": "VecNormalize on observations and rewards",
    "env_kwargs": "environment keywords for training",
    "eval": "evaluation callback: every_steps, starts, seconds, stop_after (stop once that many evaluations "
            "in a row balanced every start; 0: never), stop_figure_max (those evaluations must also have the "
            "task's figure at or below it: Track rms x - x_ref m, else rms theta rad; null: not asked), "
            "stop_patience (stop once that many evaluations in a row brought no new best; 0: never; "
            "needs final: best), "
            "final (last: the model at the end is the final one; best: the selection's best is)",
    "stagger_starts": "end each env's first episode at a random step, so the envs' episodes do not run in lockstep",
}
EVAL_KEYS = ("every_steps", "starts", "seconds", "stop_after", "stop_figure_max", "stop_patience", "final")
#: What `eval.final` may name: the model at the end of training, or the selection's best.
FINAL_CHOICES = ("last", "best")
ACTUATIONS = ("current", "voltage")
#: The recipe a task gets when no `--recipe` is named.
DEFAULT_RECIPE = "default"


@dataclass
class Recipe:
    algo: str
    task: str
    n_envs: int
    n_timesteps: int
    normalize: bool
    env_kwargs: dict
    eval: dict
    algo_kwargs: dict = field(default_factory=dict)
    #: every value as written (schedules as their "lin_X" text): what MODEL.json records
    record: dict = field(default_factory=dict)
    #: the drive whose `by_actuation` values were merged in
    actuation: str = "current"
    #: whether the `randomized` values were merged in (for `--randomize`)
    randomized: bool = False
    #: the recipe's name (`cartpend train --recipe`): "default", or NAME of a `TASK@NAME` entry
    name: str = DEFAULT_RECIPE
    #: end each env's first episode at a random step (`cartpend.training.StaggeredStarts`)
    stagger_starts: bool = False


def _file(algo: str) -> Path:
    path = HERE / f"{algo}.yml"
    if not path.exists():
        have = sorted(p.stem for p in HERE.glob("*.yml") if p.stem != "randomize")
        raise ValueError(f"algo: no recipes for {algo!r}; recipes exist for {', '.join(have)}")
    return path


def _key(task: str, name: str) -> str:
    return task if name == DEFAULT_RECIPE else f"{task}@{name}"


def names(algo: str, task: str) -> list[str]:
    """The recipe names `algo` has for `task` ("default" first where it has one)."""
    table = yaml.safe_load(_file(algo).read_text()) or {}
    found = [DEFAULT_RECIPE] if task in table else []
    return found + sorted(k.split("@", 1)[1] for k in table if k.startswith(task + "@"))


def raw(algo: str, task: str, name: str = DEFAULT_RECIPE) -> dict:
    table = yaml.safe_load(_file(algo).read_text()) or {}
    tasks = sorted({k.split("@", 1)[0] for k in table})
    if task not in tasks:
        raise ValueError(f"task: {algo}.yml has no recipe for {task!r}; it has {', '.join(tasks)}")
    if _key(task, name) not in table:
        raise ValueError(f"recipe: {algo}.yml has no recipe {name!r} for {task}; "
                         f"it has: {', '.join(names(algo, task))}")
    return copy.deepcopy(table[_key(task, name)])


def _merge(base: dict, extra: dict) -> dict:
    """`base` with `extra`'s values, nested mappings merged key by key."""
    out = copy.deepcopy(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def for_actuation(algo: str, task: str, d: dict, actuation: str) -> dict:
    """The recipe `d` with its `by_actuation` values for `actuation` merged in (and the mapping removed)."""
    if actuation not in ACTUATIONS:
        raise ValueError(f"actuation: allowed {', '.join(ACTUATIONS)}; got {actuation!r}")
    table = d.pop("by_actuation", None) or {}
    if not isinstance(table, dict):
        raise ValueError(f"{algo}.yml/{task}: by_actuation must be a mapping of drive to values, got {table!r}")
    bad = sorted(set(table) - set(ACTUATIONS))
    if bad:
        raise ValueError(f"{algo}.yml/{task}: by_actuation.{bad[0]}: unknown drive; allowed: {', '.join(ACTUATIONS)}")
    extra = table.get(actuation) or {}
    if not isinstance(extra, dict):
        raise ValueError(f"{algo}.yml/{task}: by_actuation.{actuation} must be a mapping, got {extra!r}")
    return _merge(d, extra)


def for_randomize(algo: str, task: str, d: dict, randomized: bool) -> dict:
    """The recipe `d` with its `randomized` values merged in when `randomized` (and the mapping removed)."""
    extra = d.pop("randomized", None) or {}
    if not isinstance(extra, dict):
        raise ValueError(f"{algo}.yml/{task}: randomized must be a mapping of values, got {extra!r}")
    if "by_actuation" in extra:
        raise ValueError(f"{algo}.yml/{task}: randomized.by_actuation: not allowed; put the drive's values under by_actuation")
    return _merge(d, extra) if randomized else d


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def parse_override(text: str) -> tuple[str, Any]:
    """`key=value` (value read as YAML: numbers, lists, true/false, strings)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise ValueError(f"--set: expected key=value, got {text!r}")
    try:
        parsed = yaml.safe_load(value)
    except yaml.YAMLError as e:
        raise ValueError(f"--set {key}: cannot read value {value!r} ({e})") from None
    # YAML 1.1 reads 3e-4 (no dot) as text; a number written so is meant as a number
    if isinstance(parsed, str) and _NUMBER.fullmatch(parsed.strip()):
        parsed = float(parsed)
    return key.strip(), parsed


def _apply(d: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    cur = d
    for p in parts[:-1]:
        nxt = cur.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ValueError(f"--set {key}: {p!r} is not a mapping")
        cur = nxt
    cur[parts[-1]] = value


def _allowed_algo_keys(algo: str) -> set[str]:
    params = inspect.signature(algo_class(algo).__init__).parameters
    return {k for k in params if k not in ("self", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model")}


def _positive_int(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ValueError(f"{name}: must be an int >= 1, got {v!r}")
    return v


def _flag(name: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ValueError(f"{name}: must be true or false, got {v!r}")
    return v


def linear_schedule(start: float):
    """Learning rate decaying linearly from `start` to 0 over training (SB3 passes progress 1 -> 0)."""

    def rate(progress_remaining: float) -> float:
        return progress_remaining * start

    return rate


def _schedule(name: str, v: Any, algo: str):
    if isinstance(v, dict) and name == "learning_rate":
        if algo != "ppo":
            raise ValueError(f"learning_rate: an adaptive rate follows the KL of PPO's updates; {algo} "
                             "takes a number or 'lin_X'")
        return AdaptiveRate.from_recipe(v, name)
    if isinstance(v, str) and v.startswith("lin_"):
        try:
            return linear_schedule(float(v[4:]))
        except ValueError:
            raise ValueError(f"{name}: 'lin_X' needs a number X, got {v!r}") from None
    return v


def _check_number(name: str, v: Any) -> None:
    if isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {v}")


def load(algo: str, task: str, overrides: list[tuple[str, Any]] = (), actuation: str = "current",
         randomized: bool = False, name: str = DEFAULT_RECIPE) -> Recipe:
    """The recipe `name` of `algo` for `task` on the `actuation` drive (with its `randomized` values for
    a randomized training), with `overrides` applied, checked."""
    d = for_randomize(algo, task, for_actuation(algo, task, raw(algo, task, name), actuation), randomized)
    for key, value in overrides:
        _apply(d, key, value)
    allowed = _allowed_algo_keys(algo)
    unknown = sorted(set(d) - allowed - set(OWN_KEYS))
    if unknown:
        raise ValueError(
            f"{algo}.yml/{task}: unknown hyperparameter {unknown[0]!r}; allowed: "
            f"{', '.join(sorted(OWN_KEYS))}, and {algo.upper()}'s: {', '.join(sorted(allowed))}"
        )
    ev = dict(d.pop("eval", {}) or {})
    bad = sorted(set(ev) - set(EVAL_KEYS))
    if bad:
        raise ValueError(f"eval.{bad[0]}: unknown key; allowed: {', '.join(EVAL_KEYS)}")
    ev.setdefault("every_steps", 100_000)
    ev.setdefault("starts", 10)
    ev.setdefault("seconds", 30.0)
    ev.setdefault("stop_after", 0)
    _positive_int("eval.every_steps", ev["every_steps"])
    _positive_int("eval.starts", ev["starts"])
    if isinstance(ev["stop_after"], bool) or not isinstance(ev["stop_after"], int) or not 0 <= ev["stop_after"] <= 1000:
        raise ValueError(f"eval.stop_after: must be an int in [0, 1000] (0: never stop early), got {ev['stop_after']!r}")
    ev.setdefault("stop_figure_max", None)
    fig = ev["stop_figure_max"]
    if fig is not None and (isinstance(fig, bool) or not isinstance(fig, (int, float)) or not 0 < fig <= 10):
        raise ValueError(f"eval.stop_figure_max: must be a number in (0, 10] (the task's figure: m or rad) "
                         f"or null (not asked), got {fig!r}")
    ev.setdefault("final", "last")
    if ev["final"] not in FINAL_CHOICES:
        raise ValueError(f"eval.final: must be one of {', '.join(FINAL_CHOICES)} (the model at the end, or the "
                         f"selection's best), got {ev['final']!r}")
    ev.setdefault("stop_patience", 0)
    pat = ev["stop_patience"]
    if isinstance(pat, bool) or not isinstance(pat, int) or not 0 <= pat <= 1000:
        raise ValueError(f"eval.stop_patience: must be an int in [0, 1000] (0: never), got {pat!r}")
    if pat and ev["final"] != "best":
        # stopped for want of a new best, the model of that moment is past its best by construction
        raise ValueError(f"eval.stop_patience: {pat} needs eval.final: best (the model at a patience "
                         f"stop is {pat} evaluations past the selection's best), got final: {ev['final']}")
    for k, v in d.items():
        _check_number(k, v)
    algo_kwargs = {k: _schedule(k, v, algo) for k, v in d.items() if k not in OWN_KEYS}
    env_kwargs = dict(d.get("env_kwargs", {}) or {})
    if env_kwargs.get("observation", "measured") != "history":
        # a history length means nothing to the other observation options
        env_kwargs.pop("history_length", None)
        d["env_kwargs"] = env_kwargs
    record = {**copy.deepcopy(d), "eval": dict(ev)}
    return Recipe(
        algo=algo,
        task=task,
        n_envs=_positive_int("n_envs", d.get("n_envs", 16)),
        n_timesteps=_positive_int("n_timesteps", d.get("n_timesteps", 1_000_000)),
        normalize=bool(d.get("normalize", False)),
        env_kwargs=env_kwargs,
        eval=ev,
        algo_kwargs=algo_kwargs,
        record=record,
        actuation=actuation,
        randomized=randomized,
        name=name,
        stagger_starts=_flag("stagger_starts", d.get("stagger_starts", False)),
    )


def randomize_ranges() -> dict:
    """The default domain randomization (hyperparams/randomize.yml), as the
    envs' `randomize` keyword takes it: `{path: (low, high)}`, and the scale
    groups under `"scale"`: `{name: {"factor": (low, high), "paths": [...]}}`."""
    d = yaml.safe_load((HERE / "randomize.yml").read_text()) or {}
    out: dict = {k: tuple(v) for k, v in (d.get("ranges") or {}).items()}
    scales = {
        name: {"factor": tuple(g["factor"]), "paths": list(g["paths"])} for name, g in (d.get("scales") or {}).items()
    }
    if scales:
        out["scale"] = scales
    return out
