"""An exported policy file (`cartpend export`: POLICY.json) as a policy, run by the Rust MLP.

This is what the 200 Hz rig loop runs, here behind the same interface as a loaded
SB3 bundle (`predict`, `env_kwargs`, `check_env`, `training_profile`), so that
`cartpend eval POLICY.json`, `cartpend bench --policy POLICY.json` and a `RigEnv`
user run it with neither torch nor stable-baselines3 installed. The network runs
in Rust (`_core.MlpPolicy`) on the observations the env gives; the env builds
them with the policy's observer, as for the bundle.

What the env must show it comes from the file: the observation option and layout,
the history length, the action units, the command scale and Track's reference;
files written since the wheel also carry the training env keywords and the
training profile (`source.env_kwargs`, `source.profile`), which win.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from cartpend import _core
from cartpend.policies import bundle
from cartpend.policies.export import FORMAT


def is_exported_file(path: str | Path) -> bool:
    """True for a path that names an exported policy file (a `.json` that is not a bundle's MODEL.json)."""
    return Path(path).suffix == ".json"


def _read(path: Path) -> dict:
    if not path.exists():
        raise ValueError(f"policy: no such file {path}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"policy {path}: not valid JSON ({e})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        if isinstance(data, dict) and "algo" in data and path.with_suffix(".zip").exists():
            raise ValueError(f"policy {path}: is the metadata of {path.with_suffix('.zip').name}; pass that model "
                             f"or its exported file ({path.stem}.policy.json, from `cartpend export`)")
        raise ValueError(f"policy {path}: format must be {FORMAT!r} (a file written by `cartpend export`)")
    return data


def _env_kwargs(data: dict, profile) -> dict:
    """The env keywords of the training env, from the file's `source.env_kwargs`, or rebuilt from
    its observation and command (command_range: where the scale is not the amplifier's range)."""
    src = data.get("source") or {}
    if isinstance(src.get("env_kwargs"), dict):
        return {k: v for k, v in src["env_kwargs"].items() if k in bundle.CONTRACT_KWARGS}
    o, c = data["observation"], data["command"]
    kw: dict = {"observation": o["kind"], "action_units": c["units"]}
    if o["kind"] == "history":
        kw["history_length"] = o["history_length"]
    if "reference" in o:
        kw["reference_amplitude_m"] = o["reference"]["amplitude_m"]
        kw["reference_period_s"] = o["reference"]["period_s"]
    limit = profile.get("effects.saturation." + ("max_current_a" if data["actuation"] == "current" else "max_voltage_v"))
    if c["units"] == "normalized" and not math.isclose(c["scale"], limit):
        kw["command_range"] = c["scale"]
    return kw


def read_meta(path: str | Path) -> dict:
    """The file's metadata in MODEL.json's keys (algo, env_id, task, actuation, env_kwargs, profile)."""
    path = Path(path)
    data = _read(path)
    src = data.get("source") or {}
    actuation = data.get("actuation")
    if actuation not in ("current", "voltage"):
        raise ValueError(f"policy {path}: actuation must be \"current\" or \"voltage\", got {actuation!r}")
    task = src.get("task") or "balance"
    if task not in bundle.TASK_IDS:
        raise ValueError(f"policy {path}: source.task must be one of {', '.join(bundle.TASK_IDS)}, got {task!r}")
    meta = {"algo": src.get("algo") or "mlp", "env_id": src.get("env_id") or bundle.TASK_IDS[task], "task": task,
            "actuation": actuation, "profile": src.get("profile") or "report-rig", "vecnormalize": None}
    meta["env_kwargs"] = _env_kwargs(data, _profile(meta))
    return meta


def _profile(meta: dict):
    rec = meta["profile"]
    p = _core.Profile.builtin(rec) if rec in _core.Profile.builtin_names() else _core.Profile.from_toml(rec)
    p.actuation = meta["actuation"]
    return p


class ExportedPolicy(bundle.TrainedPolicy):
    """An exported policy file: `predict(obs)` gives the env's action for env observations, as the
    SB3 model's deterministic `predict` does (within float rounding: the network runs in float64)."""

    def __init__(self, path: str | Path, name: str | None = None):
        self.path = Path(path)
        self.meta = read_meta(self.path)
        data = json.loads(self.path.read_text())
        self._width = int(data["observation"]["width"])
        self._high = np.asarray(data["action"]["high"], dtype=np.float32)
        # The Rust loader checks every field and names the bad one.
        self._mlp = _core.MlpPolicy.for_profile(str(self.path), self.training_profile())
        stem = self.path.stem
        self.name = name or (stem[: -len(".policy")] if stem.endswith(".policy") else stem)

    @property
    def observation_shape(self) -> tuple:
        return (self._width,)

    @property
    def action_high(self) -> np.ndarray:
        return self._high

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions (float32) for one observation (shape (1,)) or a batch (shape (n, 1))."""
        o = np.asarray(obs, dtype=np.float32)
        single = o.ndim == 1
        if o.shape[-1] != self._width:
            raise ValueError(f"policy {self.path.name}: observations of {self._width} entries, got shape {o.shape}")
        a = self._mlp.actions(np.ascontiguousarray(o.reshape(-1, self._width))).astype(np.float32).reshape(-1, 1)
        return a[0] if single else a
