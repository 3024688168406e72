"""The three tasks: their defaults and the spec builder.

The contract of an env (the action box and its scaling, the observation row,
the reward, termination and truncation, starts and kicks) is env-core's task
spec (`env-core/src/task.rs`), the same for the single env, the vector env,
`RigEnv` and the rig host. This module only builds a `_core.TaskSpec` from an
env's checked keywords; the env cards (`cartpend.envs`) describe it.
"""

from __future__ import annotations

import math

import numpy as np

from cartpend import _core
from cartpend._config import EnvConfig, TaskDefaults, _number


def _defaults(task: str, name: str, extra_kwargs: dict | None = None) -> TaskDefaults:
    """A task's defaults as env-core defines them, with the card's keyword docs."""
    d = _core.task_defaults(task)
    return TaskDefaults(
        name=name,
        episode_length_s=d["episode_length_s"],
        initial_low=tuple(d["initial_low"]),
        initial_high=tuple(d["initial_high"]),
        kicks=tuple(d["kicks"]),
        max_angle_rad=d["max_angle_rad"],
        layout=d["layout"],
        extra_kwargs=extra_kwargs or {},
    )


def make_spec(task: str, cfg: EnvConfig, obs_bound: list | None = None) -> "_core.TaskSpec":
    """The Rust task spec of `task` for the checked configuration `cfg`."""
    ref = {}
    if "reference_amplitude_m" in cfg.extra:
        ref["reference_amplitude_m"] = _number("reference_amplitude_m", cfg.extra["reference_amplitude_m"])
    if "reference_period_s" in cfg.extra:
        ref["reference_period_s"] = _number("reference_period_s", cfg.extra["reference_period_s"])
    return _core.TaskSpec(
        task,
        cfg.profile,
        action_low=cfg.action_low,
        action_high=cfg.action_high,
        action_scale=cfg.action_scale,
        command_limit=cfg.command_limit,
        observation=cfg.observation,
        history_length=cfg.history_length,
        obs_bound=obs_bound,
        max_angle_rad=cfg.max_angle_rad if math.isfinite(cfg.max_angle_rad) else None,
        max_steps=cfg.max_steps,
        initial_low=list(cfg.initial_low),
        initial_high=list(cfg.initial_high),
        kicks=list(cfg.kicks),
        observer_profile=cfg.observer_profile,
        **ref,
    )


class Task:
    """A task of an env: its defaults (class level) and its spec (per env)."""

    #: the task's name in env-core (`TaskKind`)
    kind = "balance"
    defaults = _defaults("balance", "Balance")

    def __init__(self, cfg: EnvConfig):
        self.cfg = cfg
        self.spec = make_spec(self.kind, cfg)
        #: entries of a row: the Rust observer's, then the task's own (Track's x_ref)
        self.obs_width = self.spec.obs_width
        self.rig_width = self.spec.observer_width
        self.extra_obs = self.obs_width - self.rig_width

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        high = np.array(self.spec.obs_bounds, dtype=np.float32)
        return -high, high

    def x_ref(self, t: float) -> float | None:
        """The cart's reference at `t` for drawing (None: the task has none)."""
        return self.spec.x_ref(t) if self.extra_obs else None


class BalanceTask(Task):
    """Balance: keep the pendulum up and the cart near the centre."""


class TrackTask(Task):
    """Track: balance while the cart follows x_ref(t) = A sin(2 pi t / T)."""

    kind = "track"
    defaults = _defaults(
        "track",
        "Track",
        {
            "reference_amplitude_m": "amplitude A of x_ref, m (default 0.2)",
            "reference_period_s": "period T of x_ref, s (default 8)",
        },
    )


class SwingUpTask(Task):
    """SwingUp: from hanging down, swing up inside the soft limits and balance."""

    kind = "swingup"
    defaults = _defaults("swingup", "SwingUp")
