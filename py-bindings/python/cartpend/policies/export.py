"""Export a stable-baselines3 MLP policy to a small JSON file the rig crate
evaluates in Rust (`rig::mlp_policy::MlpPolicy`), so that no Python runs in
the 200 Hz loop.

The file holds the deterministic actor only, and everything between a
measured reading and the amplifier command, in the order it is applied:

    observation   {"kind": "measured"|"history"|"estimate", "layout": "raw"|"trig",
                   "history_length": k|null, "width": ..., "bound": [...], "command_limit": A|V
                   [, "reference": {"amplitude_m", "period_s"}]}
                                                env-core's Observer on the readings and the
                                                commands sent; one reading clipped to +-bound;
                                                Track's x_ref(t) and dx_ref/dt after it, at
                                                the loop's time
    normalization null | {"mean", "var", "epsilon", "clip_obs"}   (VecNormalize)
    layers        [{"weight": out x in, "bias": out, "activation": ...}, ...]
    action        {"squash": "none"|"tanh", "map": "clip"|"rescale", "low", "high"[, "clip_mean"]}
    command       {"units": "normalized"|"physical", "scale": amplifier limit or 1}

PPO's `predict` clips the mean action to the action box; SAC's squashes it
with tanh and rescales [-1, 1] to the box (with gSDE, SB3 first clamps the
mean to +-clip_mean with a Hardtanh: the file's `clip_mean`). The env then clips the action to
its box and multiplies it by `scale` (A or V). `format` and `version` come
first; the Rust loader refuses any other version.

Reading the network needs torch and stable-baselines3, the optional `[sb3]`
extra: those imports sit inside the functions that read the model, so the
rest of `cartpend.policies` (and running the exported file) works without them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from cartpend import _core
from cartpend._files import refuse_inputs, write_atomically
from cartpend.policies import bundle

FORMAT = "cartpend-mlp-policy"
VERSION = 1

#: Algorithms whose MlpPolicy actor is exported (TQC's actor is SAC's).
EXPORTED_ALGOS = ("ppo", "sac", "tqc")

_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu", "ELU": "elu", "LeakyReLU": "leaky_relu", "Identity": "identity"}


def default_out_path(model_path: str | Path) -> Path:
    """`MODEL.policy.json` beside `MODEL.zip` (`MODEL.json` is the model's meta)."""
    p = Path(model_path)
    return p.with_name(p.stem + ".policy.json")


def _training_profile(meta: dict):
    """The profile the model was trained on (meta "profile": a built-in name or TOML text), or None (the default)."""
    prof = meta.get("profile")
    if prof is None or prof in _core.Profile.builtin_names():
        return prof
    return _core.Profile.from_toml(prof)


def _env_for(pol: "bundle.Policy"):
    """The env the model was trained on, rebuilt from its meta: bounds, layout and command scale come from it
    (the envs are registered: importing `cartpend.policies` imports `cartpend` first)."""
    kwargs = pol.env_kwargs()
    obs_kind = kwargs.get("observation", "measured")
    if obs_kind == "state":
        raise ValueError('env_kwargs.observation: "state" (the true state) exists only in simulation; '
                         'a rig measures: train with observation "measured", "history" or "estimate" to deploy')
    prof = _training_profile(pol.meta)
    if prof is not None:
        kwargs["profile"] = prof
    try:
        return gym.make(pol.env_id, **kwargs)
    except (ValueError, TypeError) as e:
        if obs_kind == "measured":
            raise
        raise ValueError(f"env_kwargs.observation: {obs_kind!r} cannot be exported: the environment refuses it ({e})") from None


def _layers_of(modules, activation_after_last: str = "identity") -> list[dict]:
    """Linear layers and the activation after each, from torch modules in order."""
    import torch.nn as nn

    layers: list[dict] = []
    for m in modules:
        if isinstance(m, nn.Linear):
            layers.append({"weight": m.weight.detach().cpu().double().numpy().tolist(),
                           "bias": m.bias.detach().cpu().double().numpy().tolist() if m.bias is not None
                           else [0.0] * m.out_features,
                           "activation": "identity"})
        elif type(m).__name__ in _ACTIVATIONS and layers:
            if isinstance(m, nn.LeakyReLU) and m.negative_slope != 0.01:
                raise ValueError(f"policy network: LeakyReLU slope {m.negative_slope} (only torch's default 0.01 is exported)")
            if isinstance(m, nn.ELU) and m.alpha != 1.0:
                raise ValueError(f"policy network: ELU alpha {m.alpha} (only torch's default 1.0 is exported)")
            layers[-1]["activation"] = _ACTIVATIONS[type(m).__name__]
        else:
            raise ValueError(f"policy network: module {type(m).__name__} is not an MLP layer "
                             f"(exported: Linear, {', '.join(_ACTIVATIONS)})")
    return layers


def _check_flatten(extractor) -> None:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if not isinstance(extractor, FlattenExtractor):
        raise ValueError(f"features extractor: {type(extractor).__name__}; only MlpPolicy's FlattenExtractor is exported")


def _sac_mean(actor) -> tuple[list, float | None]:
    """SAC's mean head: a Linear, or with gSDE and clip_mean > 0 SB3's Linear + Hardtanh(-c, c),
    returned as the Linear and c."""
    import torch.nn as nn

    mu = actor.mu
    if isinstance(mu, nn.Sequential):
        lin, clamp = list(mu)
        if not (isinstance(clamp, nn.Hardtanh) and clamp.min_val == -clamp.max_val > -math.inf):
            raise ValueError(f"policy: SAC's mean head {mu} is not Linear + a symmetric Hardtanh")
        return [lin], float(clamp.max_val)
    return [mu], None


def _actor_layers(model, algo: str) -> tuple[list[dict], str, str, float | None]:
    """The deterministic actor's layers, its output squash, its action map and the clamp of its
    mean before the squash (SAC with gSDE), or None."""
    pol = model.policy
    if algo == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy

        if not isinstance(pol, ActorCriticPolicy) or getattr(pol, "use_sde", False):
            raise ValueError("policy: only PPO's MlpPolicy without gSDE is exported")
        _check_flatten(pol.pi_features_extractor)
        layers = _layers_of(list(pol.mlp_extractor.policy_net) + [pol.action_net])
        return layers, "none", ("rescale" if pol.squash_output else "clip"), None
    if algo in ("sac", "tqc"):
        actor = pol.actor
        _check_flatten(actor.features_extractor)
        # deterministic gSDE is the squashed mean (the noise matrix only explores)
        head, clip_mean = _sac_mean(actor)
        return _layers_of(list(actor.latent_pi) + head), "tanh", "rescale", clip_mean
    raise ValueError(f"algo: must be one of {', '.join(EXPORTED_ALGOS)}, got {algo!r}")


def _normalization(n: "bundle.ObsNormalizer | None") -> dict | None:
    """VecNormalize's statistics; None without them (or with norm_obs off, which the bundle
    loads as an unclipped identity)."""
    if n is None or not math.isfinite(n.clip_obs):
        return None
    return {"mean": n.mean.astype(np.float64).tolist(), "var": n.var.astype(np.float64).tolist(),
            "epsilon": float(n.epsilon), "clip_obs": float(n.clip_obs)}


def _check_finite(value: Any, field: str) -> None:
    """Every number of the file must be finite: the error names the first that is not."""
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{field}.{k}" if field else k)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_finite(v, f"{field}[{i}]")
    elif isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"{field}: must be a finite number, got {value} (the model holds a non-finite value)")


def env_spec(pol: "bundle.Policy") -> dict:
    """What lies around the network of a loaded bundle (`cartpend.policies.load`): actuation,
    observation, normalisation, action box, command scaling and operating range, from the
    env the model was trained on (any SB3 model)."""
    model, meta = pol.model, pol.meta
    env = _env_for(pol)
    try:
        base = env.unwrapped
        task = base.task
        cfg = task.spec
        reference = task.spec.reference
        if task.extra_obs and (reference is None or task.extra_obs != 2):
            raise ValueError(f"task {meta.get('task')!r}: its observation has {task.extra_obs} entries beyond the "
                             f"rig's reading that the policy file cannot describe")
        if model.observation_space.shape != env.observation_space.shape:
            raise ValueError(f"observation space: the model takes {model.observation_space.shape}, "
                             f"the env {meta['env_id']} gives {env.observation_space.shape}")
        low, high = np.asarray(env.action_space.low, np.float64), np.asarray(env.action_space.high, np.float64)
        m_low, m_high = np.asarray(model.action_space.low, np.float64), np.asarray(model.action_space.high, np.float64)
        if m_low.shape != (1,) or not (np.allclose(m_low, low) and np.allclose(m_high, high)):
            raise ValueError(f"action space: the model's [{m_low}, {m_high}] is not the env's [{low}, {high}]")
        norm = _normalization(pol.normalizer)
        width = int(env.observation_space.shape[0])
        kind = cfg.observation
        history = cfg.history_length
        if norm is not None and len(norm["mean"]) != width:
            raise ValueError(f"vecnormalize: statistics of {len(norm['mean'])} entries, the observation has {width}")
        return {
            "actuation": meta["actuation"],
            "observation": {"kind": kind, "layout": cfg.layout, "history_length": history, "width": width,
                            "bound": [float(b) for b in task.spec.obs_bounds[:5 if cfg.layout == "trig" else 4]],
                            "command_limit": float(cfg.command_limit),
                            **({"reference": {"amplitude_m": float(reference[0]), "period_s": float(reference[1])}}
                               if reference is not None else {})},
            "normalization": norm,
            "action_box": (m_low.tolist(), m_high.tolist()),
            "command": {"units": cfg.action_units, "scale": float(cfg.action_scale)},
            "operating_range_rad": float(min(cfg.max_angle_rad, math.pi)),
        }
    finally:
        env.close()


def policy_dict(pol: "bundle.Policy", source: dict | None = None) -> dict:
    """The policy file's content for a loaded bundle (see the module doc)."""
    meta = pol.meta
    algo = meta.get("algo")
    layers, squash, amap, clip_mean = _actor_layers(pol.model, algo)
    spec = env_spec(pol)
    low, high = spec.pop("action_box")
    out = {
        "format": FORMAT,
        "version": VERSION,
        # what `cartpend.policies.ExportedPolicy` rebuilds the training env from (the Rust loader reads none of it)
        "source": {"algo": algo, "env_id": meta.get("env_id"), "task": meta.get("task"),
                   "env_kwargs": {k: v for k, v in meta["env_kwargs"].items() if k in bundle.CONTRACT_KWARGS},
                   "profile": meta.get("profile"), **(source or {})},
        **spec,
        "layers": layers,
        "action": {"squash": squash, "map": amap, "low": low, "high": high,
                   **({"clip_mean": clip_mean} if clip_mean is not None else {})},
    }
    _check_finite(out, "")
    return out


def export_policy(model_path: str | Path, out_path: str | Path | None = None) -> Path:
    """Writes the policy file of the model bundle `model_path` (MODEL.zip, MODEL.json and its
    VecNormalize statistics if any) to `out_path` (default `MODEL.policy.json`); returns the path."""
    try:
        import stable_baselines3
    except ImportError:
        raise ValueError('export: reading a stable-baselines3 model needs torch and stable-baselines3: '
                         'pip install "cartpend[sb3]"') from None

    model_path = Path(model_path)
    if model_path.suffix != ".zip":
        raise ValueError(f"model: expected MODEL.zip saved by `cartpend train` (SB3 model.save), got {model_path}")
    if not model_path.exists():
        raise ValueError(f"model: {model_path} does not exist")
    algo = bundle.read_meta(model_path).get("algo")
    if algo not in EXPORTED_ALGOS:
        raise ValueError(f"algo: must be one of {', '.join(EXPORTED_ALGOS)} to be exported, got {algo!r}")
    out = Path(out_path) if out_path is not None else default_out_path(model_path)
    meta = bundle.read_meta(model_path)
    vn = meta.get("vecnormalize")
    refuse_inputs(out, {"the model": model_path, "the model's meta file": bundle.meta_path(model_path),
                        "the model's VecNormalize file": model_path.parent / vn if vn else None})
    pol = bundle.load(model_path)
    d = policy_dict(pol, source={"model": model_path.name, "sb3_version": stable_baselines3.__version__})
    return write_atomically(out, json.dumps(d, allow_nan=False))
