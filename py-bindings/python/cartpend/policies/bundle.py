"""A trained policy on disk (the bundle): the model, its normalization and what it was trained on.

`cartpend train` writes a bundle of three files beside each other:

    MODEL.zip                 the stable-baselines3 model (`model.save`)
    MODEL.json                what it was trained on (see `META_KEYS`)
    MODEL.vecnormalize.pkl    the VecNormalize statistics, when trained with them

`load(path)` reads it back as a `Policy` whose `predict` normalizes
observations the way training did, so `cartpend bench`, `cartpend eval`,
`cartpend deploy` and `RigEnv` users all feed the network what it learned
on. A zip without its MODEL.json is refused (issue 34): run with a guessed
observation option and no normalization, a model trained on normalized
estimates drove the cart past the soft limit. A model trained outside
`cartpend train` needs a MODEL.json that says what it was trained on, with
at least `algo` and `vecnormalize` (see `META_KEYS` and `missing_meta_message`).
"""

from __future__ import annotations

import json
import math
import pickle
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cartpend import _core

#: Keys of MODEL.json, with their meaning (all but `algo` optional).
META_KEYS = {
    "algo": '"ppo", "sac" or "tqc"',
    "env_id": 'gymnasium id, e.g. "cartpend/Balance-v0" (default)',
    "task": '"balance", "track" or "swingup"',
    "actuation": '"current" (default) or "voltage"',
    "env_kwargs": "keywords of the environment it was trained on (observation, history_length, ...)",
    "vecnormalize": "file name of the VecNormalize statistics beside the model, or null",
    "profile": "profile it was trained on (name or TOML text)",
    "steps": "training env-steps",
    "seed": "training seed",
    "command": "the command that trained it",
    "hyperparams": "the hyperparameters it was trained with",
    "metrics": "evaluation figures (cartpend.evaluate) of this model",
    "wall_time_s": "training wall time, s",
    "provenance": "what made it: library versions, git commit, thread counts (cartpend.provenance)",
}
ALGOS = ("ppo", "sac", "tqc")
TASK_IDS = {"balance": "cartpend/Balance-v0", "track": "cartpend/Track-v0", "swingup": "cartpend/SwingUp-v0"}
#: Environment keywords that decide what the network sees and commands (Track's reference is
#: part of its observation: a policy evaluated or exported on another reference is another task).
CONTRACT_KWARGS = ("observation", "history_length", "action_units", "command_range", "reference_amplitude_m", "reference_period_s")


def algo_class(algo: str):
    """The stable-baselines3 (or sb3-contrib) class of an algorithm name.

    The imports are here, not at the top: stable-baselines3 (and torch) are the optional
    `[sb3]` extra, and a bundle's metadata reads without them."""
    if algo == "tqc":
        try:
            from sb3_contrib import TQC
        except ImportError as e:  # pragma: no cover - optional dependency
            raise ValueError('algo "tqc" needs sb3-contrib: pip install "cartpend[sb3]"') from e
        return TQC
    try:
        import stable_baselines3 as sb3
    except ImportError:
        raise ValueError(f'algo {algo!r}: a stable-baselines3 model needs torch and stable-baselines3: '
                         f'pip install "cartpend[sb3]"') from None

    try:
        return {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]
    except KeyError:
        raise ValueError(f"algo: must be one of {', '.join(ALGOS)}, got {algo!r}") from None


def meta_path(model_path: str | Path) -> Path:
    return Path(model_path).with_suffix(".json")


def _algo_from_zip(path: Path) -> str:
    """The algorithm of a saved SB3 model, from the policy class its zip names."""
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError) as e:
        raise ValueError(f"policy {path}: not a stable-baselines3 model zip ({e})") from None
    module = str((data.get("policy_class") or {}).get("__module__", ""))
    # SAC and TQC have policy modules of their own; PPO's MlpPolicy is the common ActorCriticPolicy
    for algo, mod in (("sac", "stable_baselines3.sac.policies"), ("tqc", "sb3_contrib.tqc.policies"),
                      ("ppo", "stable_baselines3.common.policies")):
        if module == mod:
            return algo
    raise ValueError(f"policy {path}: cannot tell its algorithm; write {meta_path(path).name} with \"algo\"")


def missing_meta_message(path: Path) -> str:
    """Why a zip without its MODEL.json is refused, and the MODEL.json that says what it was trained on
    (the algorithm is guessed from the zip where it can be)."""
    try:
        algo = _algo_from_zip(path)
    except ValueError:
        algo = "ppo"
    vn = path.stem + ".vecnormalize.pkl"
    example = json.dumps({"algo": algo, "task": "balance", "actuation": "current",
                          "env_kwargs": {"observation": "measured"},
                          "vecnormalize": vn if (path.parent / vn).exists() else None})
    return (f"policy {path}: {meta_path(path).name} is missing beside it, so what the model was trained on "
            f"(observation option, VecNormalize statistics, drive, task) is unknown and it is not run with a guess. "
            f"Keep the MODEL.json `cartpend train` wrote beside the zip, or write {meta_path(path)} saying it, e.g. "
            f"{example} (\"vecnormalize\": the statistics' file name beside the model, or null if trained "
            f"without VecNormalize; keys: {', '.join(META_KEYS)})")


def _read_side(path: Path) -> dict:
    side = meta_path(path)
    if not side.exists():
        raise ValueError(missing_meta_message(path))
    try:
        meta = json.loads(side.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{side}: not valid JSON ({e})") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{side}: must hold a JSON object")
    if "vecnormalize" not in meta:
        raise ValueError(f"{side}: \"vecnormalize\" is missing: say whether the model was trained on "
                         f"VecNormalize statistics, with their file name beside the model "
                         f"(e.g. \"{path.stem}.vecnormalize.pkl\"), or null if it was trained without")
    return meta


def read_meta(path: str | Path) -> dict:
    """MODEL.json checked (a zip without it is refused: `missing_meta_message`)."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"policy: no such file {path}")
    side = meta_path(path)
    meta = _read_side(path)
    unknown = sorted(set(meta) - set(META_KEYS))
    if unknown:
        raise ValueError(f"{side}: unknown key {unknown[0]!r}; allowed: {', '.join(META_KEYS)}")
    if meta.get("algo") not in ALGOS:
        raise ValueError(f"{side}: algo must be one of {', '.join(ALGOS)}, got {meta.get('algo')!r}")
    meta.setdefault("env_id", TASK_IDS.get(meta.get("task", "balance"), "cartpend/Balance-v0"))
    meta.setdefault("actuation", "current")
    if meta["actuation"] not in ("current", "voltage"):
        raise ValueError(f"{side}: actuation must be \"current\" or \"voltage\", got {meta['actuation']!r}")
    meta.setdefault("env_kwargs", {})
    if not isinstance(meta["env_kwargs"], dict):
        raise ValueError(f"{side}: env_kwargs must be an object")
    vn = meta["vecnormalize"]
    if vn is not None and (not isinstance(vn, str) or not vn):
        raise ValueError(f"{side}: vecnormalize must be a file name beside the model or null, got {vn!r}")
    if vn is not None and not (path.parent / vn).exists():
        raise ValueError(f"{side}: vecnormalize file {path.parent / vn} does not exist (the model was trained on "
                         f"those statistics: copy it beside {path.name}, or the model sees unnormalized observations)")
    return meta


@dataclass
class ObsNormalizer:
    """VecNormalize's observation transform, frozen: (obs - mean) / sqrt(var + eps), clipped."""

    mean: np.ndarray
    var: np.ndarray
    epsilon: float
    clip_obs: float

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        z = (np.asarray(obs, dtype=np.float64) - self.mean) / np.sqrt(self.var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    @classmethod
    def from_vecnormalize(cls, vn) -> "ObsNormalizer":
        return cls(np.array(vn.obs_rms.mean, dtype=np.float64), np.array(vn.obs_rms.var, dtype=np.float64),
                   float(vn.epsilon), float(vn.clip_obs))

    @classmethod
    def load(cls, path: Path) -> "ObsNormalizer":
        try:
            with open(path, "rb") as fh:
                vn = pickle.load(fh)
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as e:
            raise ValueError(f"vecnormalize {path}: cannot be read ({e})") from None
        if not hasattr(vn, "obs_rms") or not hasattr(vn.obs_rms, "mean"):
            raise ValueError(f"vecnormalize {path}: not a VecNormalize file (no obs_rms)")
        if not getattr(vn, "norm_obs", True):
            return cls(np.zeros_like(vn.obs_rms.mean), np.ones_like(vn.obs_rms.var) - float(vn.epsilon),
                       float(vn.epsilon), np.inf)
        return cls.from_vecnormalize(vn)


class TrainedPolicy:
    """What a trained policy is to an environment, from its metadata alone: its drive, task,
    observation option and training profile, and the check that an env gives it what it learned
    on. `Policy` (an SB3 bundle) and `ExportedPolicy` (its exported file, run in Rust) are both."""

    path: Path
    meta: dict
    name: str

    @property
    def observation_shape(self) -> tuple:
        """The shape of the observation it takes."""
        raise NotImplementedError

    @property
    def action_high(self) -> np.ndarray:
        """The upper bound of its action box."""
        raise NotImplementedError

    @property
    def actuation(self) -> str:
        return self.meta["actuation"]

    @property
    def env_id(self) -> str:
        return self.meta["env_id"]

    def training_profile(self):
        """The profile it was trained on (MODEL.json's `profile`: a built-in name or TOML text), in its
        drive: what its observer is built on when it is deployed, whatever rig it runs on."""
        rec = self.meta.get("profile") or "report-rig"
        p = _core.Profile.builtin(rec) if rec in _core.Profile.builtin_names() else _core.Profile.from_toml(rec)
        p.actuation = self.actuation
        return p

    def env_kwargs(self) -> dict:
        """The keywords that make an environment show this policy what it was trained on."""
        kw = {k: v for k, v in self.meta["env_kwargs"].items() if k in CONTRACT_KWARGS}
        kw["actuation"] = self.actuation
        return kw

    def check_env(self, observation_space, action_space, where: str = "env", command_range: float | None = None,
                  amplifier_range: float | None = None) -> None:
        """A clear error when an environment does not give what the policy was trained on
        (`command_range`: the env's, A or V, checked when given; a policy trained without one
        was trained at `amplifier_range`, the env's amplifier range)."""
        mine = self.observation_shape
        if tuple(observation_space.shape) != tuple(mine):
            raise ValueError(
                f"policy {self.path.name}: trained on observations of shape {mine} "
                f"(observation={self.meta['env_kwargs'].get('observation', 'measured')!r}), "
                f"but the {where} gives {tuple(observation_space.shape)}"
            )
        if not np.allclose(self.action_high, action_space.high):
            raise ValueError(
                f"policy {self.path.name}: trained with actions up to {self.action_high}, "
                f"the {where} takes up to {action_space.high} (action_units or actuation differ)"
            )
        mine = self.meta["env_kwargs"].get("command_range", amplifier_range)
        if command_range is not None and mine is not None and not math.isclose(float(mine), command_range):
            raise ValueError(
                f"policy {self.path.name}: trained with command_range={mine}, "
                f"the {where} has command_range={command_range}"
            )


@dataclass
class Policy(TrainedPolicy):
    """A loaded SB3 bundle: `predict(obs)` gives the deterministic action as training saw it."""

    path: Path
    meta: dict
    model: Any
    normalizer: ObsNormalizer | None = None
    name: str = field(default="")

    def __post_init__(self):
        self.name = self.name or self.path.stem
        width = int(np.prod(self.model.observation_space.shape))
        if self.normalizer is not None and self.normalizer.mean.shape != (width,):
            raise ValueError(
                f"vecnormalize {self.meta.get('vecnormalize')}: statistics for {self.normalizer.mean.shape[0]} "
                f"observation entries, but the model {self.path.name} takes {width}"
            )

    @property
    def observation_shape(self) -> tuple:
        return self.model.observation_space.shape

    @property
    def action_high(self) -> np.ndarray:
        return self.model.action_space.high

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions for one observation or a batch (normalized first, if trained so)."""
        if self.normalizer is not None:
            obs = self.normalizer(obs)
        action, _ = self.model.predict(obs, deterministic=True)
        return action


#: The shipped policies: `cartpend/pretrained/` beside this package.
PRETRAINED = Path(__file__).parent.parent / "pretrained"


def load(path: str | Path) -> Policy:
    """The bundle written by `cartpend train` (a zip with its MODEL.json) as a `Policy` (`cartpend.policies.load`
    also takes an exported file)."""
    path = Path(path)
    meta = read_meta(path)
    try:
        cls = algo_class(meta["algo"])
    except ValueError as e:
        exported = path.with_name(path.stem + ".policy.json")
        hint = "its exported file" + (f" {exported.name} beside it" if exported.exists() else " (`cartpend export`)")
        raise ValueError(f"policy {path.name}: {e}; or run {hint}, which needs neither") from None
    model = cls.load(str(path), device="cpu")
    normalizer = None
    if meta.get("vecnormalize"):
        vpath = path.parent / meta["vecnormalize"]
        if not vpath.exists():
            raise ValueError(f"{meta_path(path)}: vecnormalize file {vpath} does not exist")
        normalizer = ObsNormalizer.load(vpath)
    return Policy(path, meta, model, normalizer)


def save(model, path: str | Path, meta: dict, vecnormalize=None) -> Path:
    """Writes MODEL.zip, MODEL.json and (with `vecnormalize`) MODEL.vecnormalize.pkl."""
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_suffix(".zip")
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(path))
    meta = dict(meta)
    meta["vecnormalize"] = None
    if vecnormalize is not None:
        vname = path.stem + ".vecnormalize.pkl"
        vecnormalize.save(str(path.parent / vname))
        meta["vecnormalize"] = vname
    unknown = sorted(set(meta) - set(META_KEYS))
    if unknown:
        raise ValueError(f"meta: unknown key {unknown[0]!r}")
    meta_path(path).write_text(json.dumps(meta, indent=2, default=float))
    return path
