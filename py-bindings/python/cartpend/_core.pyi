"""Type stubs of `cartpend._core`, the Rust extension (pyo3 + numpy)."""

from os import PathLike
from typing import Any

import numpy as np
import numpy.typing as npt

class Profile:
    """A rig profile; every value range-checked (ValueError names the field)."""

    @staticmethod
    def builtin(name: str) -> Profile: ...
    @staticmethod
    def builtin_names() -> list[str]: ...
    @staticmethod
    def from_path(path: str | PathLike[str]) -> Profile: ...
    @staticmethod
    def from_toml(text: str) -> Profile: ...
    @staticmethod
    def from_dict(d: dict[str, Any]) -> Profile: ...
    @staticmethod
    def ideal(actuation: str = "current") -> Profile: ...
    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def actuation(self) -> str: ...
    @actuation.setter
    def actuation(self, value: str) -> None: ...
    def get(self, path: str) -> float: ...
    def set(self, path: str, value: float) -> None: ...
    def is_on(self, effect: str) -> bool: ...
    def set_on(self, effect: str, on: bool) -> None: ...
    def set_randomize(self, path: str, low: float, high: float) -> None: ...
    def randomize(self) -> list[tuple[str, float, float]]: ...
    def effects_on(self) -> list[str]: ...
    def to_toml(self) -> str: ...
    def copy(self) -> Profile: ...
    def __eq__(self, other: object) -> bool: ...

class Batch:
    """N rigs of one profile, stepped together (rayon, GIL released above 64)."""

    def __init__(
        self,
        profile: Profile,
        num_envs: int,
        seed: int,
        initial_low: list[float],
        initial_high: list[float],
        kicks: list[tuple[float, float]],
        action_low: float,
        action_high: float,
        action_scale: float,
        observation: str = "measured",
        layout: str = "raw",
        obs_bound: list[float] | None = None,
        history_length: int = 4,
        command_limit: float | None = None,
    ) -> None:
        """`observation`: "measured", "state", "history" or "estimate"."""
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_width(self) -> int: ...
    @property
    def obs_bounds(self) -> list[float]: ...
    @property
    def period_s(self) -> float: ...
    @property
    def unit(self) -> str: ...
    @property
    def profile(self) -> Profile: ...
    def step_one(
        self, action: Any, width: int
    ) -> tuple[npt.NDArray[np.float32], float, float, float, float, int, float]: ...
    def step(
        self,
        action: Any,
        obs: npt.NDArray[np.float32],
        state: npt.NDArray[np.float64],
        steps: npt.NDArray[np.int64],
        applied: npt.NDArray[np.float64],
        active: npt.NDArray[np.bool_] | None = None,
    ) -> None: ...
    def fill(
        self,
        obs: npt.NDArray[np.float32],
        state: npt.NDArray[np.float64],
        steps: npt.NDArray[np.int64],
        applied: npt.NDArray[np.float64],
    ) -> None: ...
    def reset_all(self, seed: int | None = None) -> None: ...
    def reset_env(self, i: int, seed: int | None = None) -> None: ...
    def reset_where(self, mask: npt.NDArray[np.bool_]) -> None: ...
    def observation(self, i: int, width: int = 0) -> npt.NDArray[np.float32]: ...
    def reading(self, i: int) -> tuple[float, float, float, float]: ...
    def state(self, i: int) -> tuple[float, float, float, float]: ...
    def set_state(self, i: int, s: list[float]) -> None: ...
    def applied(self, i: int) -> float: ...
    def steps(self, i: int) -> int: ...
    def amp_limit(self, i: int) -> float: ...
    def soft_limit_m(self, i: int) -> float: ...
    def rail_half_length_m(self, i: int) -> float: ...
    def kick(self, i: int, delta_theta_dot_rad_s: float) -> None: ...

class Observer:
    """The batch's observer for one rig fed from outside (RigEnv): each
    period's measured reading and the command sent give the observation row."""

    def __init__(self, kind: str, layout: str, profile: Profile, command_limit: float, history_length: int = 4) -> None: ...
    @property
    def width(self) -> int: ...
    @property
    def bounds(self) -> list[float]: ...
    @property
    def kind(self) -> str: ...
    def reset(self, reading: list[float] | tuple[float, float, float, float]) -> None: ...
    def update(self, reading: list[float] | tuple[float, float, float, float], command: float) -> None: ...
    def observation(self) -> npt.NDArray[np.float32]: ...

def catalog() -> list[dict[str, Any]]: ...
def rig_params() -> list[dict[str, Any]]: ...
def effect_names() -> list[str]: ...

# ---------------------------------------------------------------- baselines

class Controller:
    """A Rust controller of the `baselines` crate (Table 7 LQR cases, integral LQR, swing-up)."""

    def __init__(self, name: str, profile_toml: str | None = None) -> None: ...
    def command(self, obs: list[float] | tuple[float, float, float, float]) -> float:
        """Amplifier command (A or V) for a measured `[x, x_dot, theta, theta_dot]`."""
    def reset(self) -> None: ...
    @property
    def name(self) -> str: ...

def lqr_design(actuation_mode: str, q: list[float], r: float, profile_toml: str | None = None) -> str:
    """JSON: K and the continuous/discrete open- and closed-loop eigenvalues."""
def controller_names(actuation_mode: str) -> list[str]: ...
def variant_names(profile_toml: str | None = None) -> list[str]: ...
def variant_profile(variant: str, profile_toml: str | None = None) -> str: ...
def run_job(
    controller: str,
    actuation_mode: str,
    variant: str,
    seed: int,
    seconds: float,
    initial: list[float],
    kicks: list[tuple[float, float]],
    profile_toml: str | None = None,
) -> Any: ...
def figures(
    t_s: npt.NDArray[np.float64],
    states_flat: npt.NDArray[np.float64],
    commands: npt.NDArray[np.float64],
    soft_limit_m: float,
) -> str: ...
def critical_angle(
    controller: str,
    actuation_mode: str,
    hi_rad: float = 1.2,
    tol_rad: float = 0.005,
    seed: int = 0,
    profile_toml: str | None = None,
) -> float: ...

# ---------------------------------------------------------------- rig

def deploy_policy(
    rig_url: str,
    seconds: float,
    log_path: str | PathLike[str],
    policy: Any,
    name: str = "python-policy",
    range_rad: float = 0.5,
    profile: str = "report-rig",
    status_every_s: float = 0.5,
    startup: bool = False,
    homing: str = "switches",
    encoder_zero_counts: int = 0,
    sensor_timeout_periods: int = 3,
    max_misses: int = 5,
    rt_priority: int = 80,
) -> dict[str, Any]:
    """Runs `policy(obs) -> command` in the Rust 200 Hz loop on a rig; returns the report."""

def timer_probe(seconds: float, period_s: float = 0.005, rt_priority: int = 80) -> dict[str, Any]:
    """A bare loop's period error on this machine (the peer of the loop's figures)."""

class RigSession:
    """The 200 Hz loop on a rig, driven step by step (what `cartpend.RigEnv` runs on)."""

    def __init__(
        self,
        rig_url: str,
        log_dir: str | PathLike[str],
        episode_s: float,
        range_rad: float,
        in_range_rad: float | None,
        profile_toml: str | None = None,
        profile_name: str = "report-rig",
        policy_name: str = "cartpend.RigEnv",
        startup: str = "full",
        homing: str = "switches",
        encoder_zero_counts: int = 0,
        action_timeout_s: float = 0.002,
        soft_limit_m: float = 0.5,
        sensor_timeout_periods: int = 3,
        max_misses: int = 5,
        rt_priority: int = 80,
    ) -> None: ...
    def reset(self, on_stage: Any = None) -> tuple[list[float], float]:
        """Start-up (each stage passed to `on_stage(name, description)`), then the first observation `([x, x_dot, theta, theta_dot], t_s)`."""
    def step(self, command: float) -> tuple[list[float], float, bool, dict[str, Any] | None]:
        """`(obs, t_s, previous_command_late, ended)`; `ended` is None or the run's end."""
    def close(self) -> None: ...
    @property
    def running(self) -> bool: ...
    @property
    def calibration(self) -> tuple[int, float] | None: ...
