"""The three tasks, by the name env-core gives them, around their spec.

The contract of an env (the action box and its scaling, the observation row,
the reward, termination and truncation, starts and kicks) is env-core's task
spec (`env-core/src/task.rs`), built from the env's keywords in Rust
(`env-core/src/options.rs`), the same for the single env, the vector env,
`RigEnv` and the rig host. A `Task` holds that spec and the numpy views of it
the gymnasium spaces need; the env cards (`cartpend.envs`) describe it.
"""

from __future__ import annotations

import numpy as np

from cartpend import _core


class Task:
    """A task of an env: its name in env-core (class level) and its spec (per env)."""

    #: the task's name in env-core (`TaskKind`)
    kind = "balance"

    def __init__(self, spec: "_core.TaskSpec"):
        self.spec = spec
        #: entries of a row: the Rust observer's, then the task's own (Track's x_ref)
        self.obs_width = spec.obs_width
        self.rig_width = spec.observer_width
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


class SwingUpTask(Task):
    """SwingUp: from hanging down, swing up inside the soft limits and balance."""

    kind = "swingup"
