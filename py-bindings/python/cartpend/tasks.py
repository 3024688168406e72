"""The three tasks: defaults, observation layout, reward and termination.

Each task is written twice, once on Python floats (the single environment,
where numpy calls on scalars would cost more than the physics) and once on
numpy arrays (the vector environment, no per-environment Python work). Both
forms are the same formula; the tests check that they agree.
"""

from __future__ import annotations

import math

import numpy as np

from cartpend._config import EnvConfig, TaskDefaults, _number, make_observer

#: Weights of the reward factors (see each environment's card).
CENTRE_WEIGHT = 0.5
EFFORT_WEIGHT = 0.1
TRACK_ERROR_SCALE_M = 0.25

#: Observation bounds of one reading (the rail's hard stops are at +-0.77 m);
#: the Rust observer (`env-core/src/observation.rs`) owns them, these mirror it for the cards.
X_BOUND_M = 1.0
X_DOT_BOUND_M_S = 10.0
THETA_BOUND_RAD = math.pi
THETA_DOT_BOUND_RAD_S = 50.0


class Task:
    """Balance: keep the pendulum up and the cart near the centre."""

    defaults = TaskDefaults(
        name="Balance",
        episode_length_s=10.0,
        initial_low=(-0.05, -0.05, -0.2, -0.2),
        initial_high=(0.05, 0.05, 0.2, 0.2),
        kicks=((3.0, 0.6), (6.0, -0.6)),
        max_angle_rad=0.5,
        layout="raw",
    )
    #: observation entries after the rig's (filled by the task)
    extra_obs = 0

    def __init__(self, cfg: EnvConfig):
        self.cfg = cfg
        self.x_limit = cfg.x_limit_m
        self.max_angle = cfg.max_angle_rad
        self.inv_limit = 1.0 / cfg.command_limit
        self.inv_x2 = 1.0 / (cfg.x_limit_m**2) if cfg.x_limit_m > 0 else 0.0
        self.period_s = cfg.period_s
        self.max_steps = cfg.max_steps
        observer = make_observer(cfg)
        #: entries the Rust observer writes (the task's own follow)
        self.rig_width = observer.width
        self._rig_bounds = list(observer.bounds)

    @property
    def obs_width(self) -> int:
        return self.rig_width + self.extra_obs

    def rig_bounds(self) -> list:
        """Bounds of the observer's entries, from the Rust observer; rows are clipped to them (in Rust)."""
        return list(self._rig_bounds)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        high = np.array(self.rig_bounds() + self.extra_high(), dtype=np.float32)
        return -high, high

    def extra_high(self) -> list:
        return []

    # -- scalar form (single environment)
    def reward(self, x: float, theta: float, applied: float, t: float) -> float:
        e = x * x * self.inv_x2
        u = applied * self.inv_limit
        return (
            0.5
            * (1.0 + math.cos(theta))
            * (1.0 - CENTRE_WEIGHT * (e if e < 1.0 else 1.0))
            * (1.0 - EFFORT_WEIGHT * min(u * u, 1.0))
        )

    def terminated(self, x: float, theta: float) -> bool:
        return abs(theta) > self.max_angle or abs(x) >= self.x_limit

    def termination_cause(self, x: float, theta: float, terminated: bool, truncated: bool) -> str | None:
        """`"angle"` or `"soft_limit"` when terminated, `"time_limit"` when only truncated, else None."""
        if terminated:
            return "angle" if abs(theta) > self.max_angle else "soft_limit"
        return "time_limit" if truncated else None

    def extra(self, obs, t: float) -> None:
        """Fills the task's own observation entries (none for Balance)."""

    # -- vector form
    def reward_vec(self, x: np.ndarray, theta: np.ndarray, applied: np.ndarray, t: np.ndarray) -> np.ndarray:
        e = np.minimum(x * x * self.inv_x2, 1.0)
        u = np.minimum(np.square(applied * self.inv_limit), 1.0)
        return 0.5 * (1.0 + np.cos(theta)) * (1.0 - CENTRE_WEIGHT * e) * (1.0 - EFFORT_WEIGHT * u)

    def terminated_vec(self, x: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return (np.abs(theta) > self.max_angle) | (np.abs(x) >= self.x_limit)

    def termination_cause_vec(self, x, theta, terminated, truncated) -> tuple[np.ndarray, np.ndarray]:
        """Per environment as `termination_cause` (object array, None where
        neither), and the mask of environments that have one."""
        causes = np.full(len(x), None, dtype=object)
        causes[truncated] = "time_limit"
        causes[terminated] = np.where(np.abs(theta[terminated]) > self.max_angle, "angle", "soft_limit")
        return causes, terminated | truncated

    def extra_vec(self, obs: np.ndarray, t: np.ndarray) -> None:
        pass


class BalanceTask(Task):
    pass


class TrackTask(Task):
    """Track: balance while the cart follows x_ref(t) = A sin(2 pi t / T)."""

    defaults = TaskDefaults(
        name="Track",
        episode_length_s=20.0,
        initial_low=(-0.05, -0.05, -0.2, -0.2),
        initial_high=(0.05, 0.05, 0.2, 0.2),
        kicks=(),
        max_angle_rad=0.5,
        layout="raw",
        extra_kwargs={
            "reference_amplitude_m": "amplitude A of x_ref, m (default 0.2)",
            "reference_period_s": "period T of x_ref, s (default 8)",
        },
    )
    extra_obs = 1

    def __init__(self, cfg: EnvConfig):
        super().__init__(cfg)
        self.amplitude = _number("reference_amplitude_m", cfg.extra.get("reference_amplitude_m", 0.2))
        self.ref_period = _number("reference_period_s", cfg.extra.get("reference_period_s", 8.0))
        if not 0 <= self.amplitude < cfg.x_limit_m:
            raise ValueError(
                f"reference_amplitude_m: must be in [0, {cfg.x_limit_m}) m (inside the soft limit), got {self.amplitude}"
            )
        if self.ref_period <= 0:
            raise ValueError(f"reference_period_s: must be > 0 s, got {self.ref_period}")
        self.omega = 2.0 * math.pi / self.ref_period
        self.inv_e2 = 1.0 / TRACK_ERROR_SCALE_M**2

    def extra_high(self) -> list:
        return [self.amplitude]

    def x_ref(self, t: float) -> float:
        return self.amplitude * math.sin(self.omega * t)

    def reward(self, x: float, theta: float, applied: float, t: float) -> float:
        err = x - self.amplitude * math.sin(self.omega * t)
        e = err * err * self.inv_e2
        u = applied * self.inv_limit
        return (
            0.5
            * (1.0 + math.cos(theta))
            * (1.0 - CENTRE_WEIGHT * (e if e < 1.0 else 1.0))
            * (1.0 - EFFORT_WEIGHT * min(u * u, 1.0))
        )

    def extra(self, obs, t: float) -> None:
        obs[self.rig_width] = self.amplitude * math.sin(self.omega * t)

    def reward_vec(self, x, theta, applied, t):
        err = x - self.amplitude * np.sin(self.omega * t)
        e = np.minimum(err * err * self.inv_e2, 1.0)
        u = np.minimum(np.square(applied * self.inv_limit), 1.0)
        return 0.5 * (1.0 + np.cos(theta)) * (1.0 - CENTRE_WEIGHT * e) * (1.0 - EFFORT_WEIGHT * u)

    def extra_vec(self, obs, t):
        obs[:, self.rig_width] = self.amplitude * np.sin(self.omega * t)


class SwingUpTask(Task):
    """SwingUp: from hanging down, swing up inside the soft limits and balance."""

    defaults = TaskDefaults(
        name="SwingUp",
        episode_length_s=10.0,
        initial_low=(-0.05, -0.05, math.pi - 0.05, -0.05),
        initial_high=(0.05, 0.05, math.pi + 0.05, 0.05),
        kicks=(),
        max_angle_rad=None,
        layout="trig",
    )

    def terminated(self, x: float, theta: float) -> bool:
        return abs(x) >= self.x_limit

    def terminated_vec(self, x, theta):
        return np.abs(x) >= self.x_limit
