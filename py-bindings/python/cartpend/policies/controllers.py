"""The designed controllers as policies, beside trained ones, with their name tables.

The tables say which designed controller each task and drive is compared with
(Balance: the report's best LQR of Table 7; Track: the integral LQR; SwingUp:
the energy swing-up). `RustPolicy` wraps a controller of the Rust `baselines` crate (the report's
Table 7 LQR variants, integral LQR) with stable-baselines3's
`predict(obs) -> (action, state)`, so a benchmark treats an LQR and a
trained policy alike. The controller itself runs in Rust; only the call
crosses into Python.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cartpend import _core
from cartpend._config import load_profile

#: The LQR each drive is compared with: the report's best controllers (Table 7).
LQR_BY_ACTUATION = {"current": "lqr-current-deadzone", "voltage": "lqr-voltage-filtered"}
#: Track's baseline: the integral LQR (LQI) following the task's default reference.
LQI_BY_ACTUATION = {"current": "lqi-track-current", "voltage": "lqi-track-voltage"}
#: SwingUp's baseline: the energy swing-up handing over to the filtered LQR, where the Rust
#: registry builds one (both drives).
SWINGUP_BY_ACTUATION = {a: n for a in ("current", "voltage") if (n := _core.swingup_controller_name(a)) is not None}
#: The designed controller each task's learned policy is compared with, in the same runs.
PEER_BY_TASK = {"balance": LQR_BY_ACTUATION, "track": LQI_BY_ACTUATION, "swingup": SWINGUP_BY_ACTUATION}


def peer_name(task: str, actuation: str) -> str | None:
    """The designed controller a learned policy of `task` on `actuation` is compared with, or
    None where none is built."""
    return PEER_BY_TASK.get(task, {}).get(actuation)


def is_controller_name(target: Any) -> bool:
    """True for the name of a designed controller ("lqr", "lqr-current-deadzone", "lqi-..."), which
    is built here, not loaded from a file: one rule for `evaluate` and `cartpend eval`."""
    return isinstance(target, (str, Path)) and str(target).startswith(("lqr", "lqi", "swingup-energy"))


def controller_task(name: str) -> str:
    """The task a designed controller is made for: "track" (the LQI), "swingup" (the energy
    swing-up) or "balance" (every LQR)."""
    if name.startswith("lqi-track"):
        return "track"
    if name.startswith("swingup-energy"):
        return "swingup"
    return "balance"


def lqr_design(actuation: str = "current", q=(55.0, 1.0, 580.0, 1.0), r: float = 1.0, profile=None) -> dict:
    """The report's design: ZOH model (eq. 26 or 28), discrete LQR. Returns K and eigenvalues."""
    prof = None if profile is None else _core.load_profile(profile)
    return _core.lqr_design(actuation, [float(v) for v in q], float(r), prof)


def controller_names(actuation: str, *, track: bool = False, swingup: bool = False) -> list[str]:
    """Rust controllers available for `actuation` ("current" or "voltage"); with
    `track=True` also the integral LQR that follows Track's default reference, with
    `swingup=True` also SwingUp's energy swing-up for the drive."""
    names = list(_core.controller_names(actuation))
    if track:
        names.append(_core.track_controller_name(actuation))
    if swingup and _core.swingup_controller_name(actuation) is not None:
        names.append(_core.swingup_controller_name(actuation))
    return names


def is_swingup_controller(name: str) -> bool:
    """True for SwingUp's designed controller, which reads SwingUp's observation."""
    return name in SWINGUP_BY_ACTUATION.values()


class RustPolicy:
    """A Rust controller with stable-baselines3's `predict`.

    Observations are the environment's measured ones (first four entries:
    x, x_dot, theta, theta_dot); actions come back normalized to [-1, 1] of the
    amplifier range (the environments' default `action_units`), or in A / V
    with `action_units="physical"`.
    """

    def __init__(self, name: str, *, actuation: str = "current", profile: Any = None, action_units: str = "normalized"):
        if action_units not in ("normalized", "physical"):
            raise ValueError(f'action_units: must be "normalized" or "physical", got {action_units!r}')
        if name not in controller_names(actuation, track=True, swingup=True):
            allowed = ", ".join(controller_names(actuation, track=True, swingup=True))
            raise ValueError(f"controller: {name!r} is not for {actuation} drive; allowed: {allowed}")
        self.name = name
        self.actuation = actuation
        self.action_units = action_units
        #: SwingUp's observation is [x, x_dot, cos theta, sin theta, theta_dot]; its controller
        #: takes [x, x_dot, theta, theta_dot], theta from the two.
        self._swingup = is_swingup_controller(name)
        prof = load_profile(profile if profile is not None else "report-rig")
        limit_key = "max_current_a" if actuation == "current" else "max_voltage_v"
        self.amplifier_limit = prof.get(f"effects.saturation.{limit_key}")
        self._profile = prof
        self._controllers: list = []

    def _ensure(self, n: int) -> None:
        while len(self._controllers) < n:
            self._controllers.append(_core.Controller(self.name, self._profile))

    def reset(self) -> None:
        for c in self._controllers:
            c.reset()

    def start(self, n: int) -> None:
        """Starts `n` runs side by side: one controller state each (a batch `predict` takes n
        observations), every one reset."""
        self._ensure(n)
        self.reset()

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs2 = obs.reshape(1, -1) if single else obs
        self._ensure(len(obs2))
        if episode_start is not None:
            for i, start in enumerate(np.atleast_1d(episode_start)):
                if start:
                    self._controllers[i].reset()
        if self._swingup:
            if obs2.shape[1] != 5:
                raise ValueError(f"observation: {self.name} reads SwingUp's 5 entries, got {obs2.shape[1]}")
            obs2 = np.column_stack([obs2[:, 0], obs2[:, 1], np.arctan2(obs2[:, 3], obs2[:, 2]), obs2[:, 4]])
        u = np.array([c.command(o[:4].tolist()) for c, o in zip(self._controllers, obs2)], dtype=np.float64)
        if self.action_units == "normalized":
            u = np.clip(u / self.amplifier_limit, -1.0, 1.0)
        act = u.astype(np.float32).reshape(-1, 1)
        return (act[0] if single else act), None
