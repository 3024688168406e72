"""Vector environments: one `gymnasium.vector.VectorEnv` over the Rust batch.

A step is one call into Rust (parallel with rayon, the GIL released) that
scales the actions, steps the rigs, runs the autoreset and writes
observations, rewards, terminated / truncated flags and termination causes
into arrays allocated once, by the task spec (`env-core/src/task.rs`). No
Python code runs per environment, except building `final_obs` for the
environments that just finished in same-step mode.

Environment i is seeded with `seed + i` and is bit-for-bit the single
environment seeded `seed + i`, through its resets too.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from cartpend import _core
from cartpend._config import NotCopyable, make_batch, task_spec
from cartpend.render import EnvView
from cartpend.tasks import BalanceTask, SwingUpTask, Task, TrackTask  # noqa: F401 (TrackTask: re-exported)

#: More environments than this would not fit in memory (each keeps its model, observer and buffers).
MAX_NUM_ENVS = 1_000_000

#: cause code (`_core.Batch.step`) -> name, as an object array for fancy indexing
_CAUSE_NAMES = np.array(_core.cause_names(), dtype=object)

_MODES = {
    "next_step": AutoresetMode.NEXT_STEP,
    "same_step": AutoresetMode.SAME_STEP,
}


class CartPendVectorEnv(NotCopyable, VectorEnv):
    """N copies of a cartpend task stepped together in Rust.

    Keywords: those of the single environment (see its card) plus
    `num_envs` and `autoreset_mode` (`"next_step"`, the gymnasium default, or
    `"same_step"`, also as `gymnasium.vector.AutoresetMode`).

    Autoreset, next-step: the step after an environment terminates or
    truncates resets it (its action is ignored) and returns the first
    observation with reward 0 and both flags False. Same-step: a finished
    environment is reset in the same step; the returned observation is the
    reset one, and `infos["final_obs"]` (object array, `None` for the others,
    mask `infos["_final_obs"]`) holds the last observation, `infos["final_info"]`
    its info.

    At an episode's end `infos["termination"]` (object array, None for the
    envs still running, mask `infos["_termination"]`) holds the cause:
    `"angle"`, `"soft_limit"` (terminated) or `"time_limit"` (truncated).
    """

    metadata = {
        "render_modes": ["rgb_array", "human"],
        "render_fps": 50,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }
    task_class: type[Task] = Task

    def __init__(self, num_envs: int = 1, autoreset_mode: Any = "next_step", **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)):
            raise TypeError(f"num_envs: must be an int, got {type(num_envs).__name__}")
        if not 1 <= num_envs <= MAX_NUM_ENVS:
            raise ValueError(f"num_envs: must be in [1, {MAX_NUM_ENVS}], got {num_envs}")
        if isinstance(autoreset_mode, AutoresetMode):
            mode = autoreset_mode
        elif autoreset_mode in _MODES:
            mode = _MODES[autoreset_mode]
        else:
            raise ValueError(
                f"autoreset_mode: must be \"next_step\" or \"same_step\" (or AutoresetMode.NEXT_STEP / "
                f"SAME_STEP), got {autoreset_mode!r}"
            )
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode: {mode} is not supported; use NEXT_STEP or SAME_STEP")
        spec, self.render_mode = task_spec(type(self).__name__, self.task_class.kind, kwargs)
        self.task = self.task_class(spec)
        self.num_envs = n = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self._width = self.task.obs_width
        same_step = mode is AutoresetMode.SAME_STEP
        self._batch = make_batch(spec, n, 0, "same_step" if same_step else "next_step")

        self.single_action_space = spaces.Box(spec.action_low, spec.action_high, shape=(1,), dtype=np.float32)
        low, high = self.task.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)

        # buffers, allocated once
        self._obs = np.zeros((n, self._width), dtype=np.float32)
        self._final_obs = np.zeros((n, self._width), dtype=np.float32) if same_step else None
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._cause = np.zeros(n, dtype=np.uint8)
        self._seeded = False
        self._view = EnvView(spec, self.metadata["render_fps"])

    # -- gymnasium API
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Resets every env, or with `options={"reset_mask": mask}` (gymnasium's) only those where the
        bool array `mask` is True, each continuing its own stream (no seed then)."""
        if options:
            return self._reset_masked(seed, options)
        b, n = self._batch, self.num_envs
        if seed is None:
            if not self._seeded:
                base = int(np.random.SeedSequence().generate_state(1, np.uint64)[0] >> np.uint64(1))
                b.reset_all(base)
            else:
                b.reset_all(None)
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            if not 0 <= seed <= 2**64 - n:
                # environment i is seeded seed + i, a 64-bit unsigned number
                raise ValueError(f"seed: must be an int in [0, 2**64 - num_envs], got {seed}")
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(int(seed))
            b.reset_all(int(seed))
        else:
            try:
                seeds = list(seed)
            except TypeError:
                raise TypeError(f"seed: must be an int, a list of ints (one per environment) or None, got {type(seed).__name__}") from None
            if len(seeds) != n:
                raise ValueError(f"seed: a list of seeds needs one per environment ({n}), got {len(seeds)}")
            for i, s in enumerate(seeds):
                if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or not 0 <= s < 2**64):
                    raise ValueError(f"seed[{i}]: must be an int in [0, 2**64) or None, got {s!r}")
            for i, s in enumerate(seeds):
                b.reset_env(i, None if s is None else int(s))
        self._seeded = True
        b.observe(self._obs)
        return self._obs.copy(), {}

    def _reset_masked(self, seed, options: dict):
        unknown = sorted(set(options) - {"reset_mask"})
        if unknown:
            raise ValueError(f"options: only 'reset_mask' is supported, got {unknown}")
        mask = np.asarray(options["reset_mask"])
        if mask.dtype != bool or mask.shape != (self.num_envs,):
            raise ValueError(f"options.reset_mask: must be a bool array of num_envs ({self.num_envs}) entries, "
                             f"got {mask.dtype} of shape {mask.shape}")
        if seed is not None:
            raise ValueError("seed: not with options.reset_mask (the envs it resets continue their own streams)")
        if not self._seeded:
            raise ValueError("options.reset_mask: reset every env once first")
        for i in np.flatnonzero(mask):
            self._batch.reset_env(int(i), None)
        self._batch.observe(self._obs)
        return self._obs.copy(), {}

    def step(self, actions):
        terminated, truncated = self._terminated, self._truncated
        try:
            finished = self._batch.step(actions, self._obs, self._rewards, terminated, truncated, self._cause, self._final_obs)
        except RuntimeError as e:
            if "borrowed" not in str(e):
                raise
            raise RuntimeError(f"{type(self).__name__}.step: called from two threads at once; a vector env (and its "
                               f"buffers) belongs to one thread at a time: make one per thread") from None
        infos: dict = {}
        if finished:
            done = terminated | truncated
            # an object array is None where np.empty leaves it; names only where an episode ended
            termination = np.empty(self.num_envs, dtype=object)
            ended = np.flatnonzero(done)
            termination[ended] = _CAUSE_NAMES[self._cause[ended]]
            infos = {"termination": termination, "_termination": done}
            if self._final_obs is not None:
                final = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final[i] = self._final_obs[i].copy()
                infos.update({"final_obs": final, "_final_obs": done.copy(), "final_info": dict(infos), "_final_info": done.copy()})
        if self.render_mode == "human":
            self.render()
        return self._obs.copy(), self._rewards.copy(), terminated.copy(), truncated.copy(), infos

    def render(self):
        """A frame of environment 0 (rgb_array), or shows it (human)."""
        b = self._batch
        x, _, theta, _ = b.state(0)
        return self._view.draw(self.render_mode, x, theta, b.applied(0), self.task.x_ref(b.time_s(0)))

    def close_extras(self, **kwargs):
        self._view.close()

    # -- extras
    @property
    def states(self) -> np.ndarray:
        """True states, shape (N, 4): `[x_m, x_dot_m_s, theta_rad, theta_dot_rad_s]` (float64)."""
        return self._batch.states()

    @property
    def applied_commands(self) -> np.ndarray:
        """Commands that reached the motors in the last period, A or V."""
        return self._batch.applied_all()

    @property
    def profile(self):
        return self._batch.profile

    def kick(self, env_index: int, delta_theta_dot_rad_s: float) -> None:
        if isinstance(env_index, bool) or not isinstance(env_index, (int, np.integer)) or not 0 <= env_index < self.num_envs:
            raise ValueError(f"env_index: must be an int in [0, {self.num_envs}), got {env_index!r}")
        self._batch.kick(int(env_index), float(delta_theta_dot_rad_s))


class BalanceVectorEnv(CartPendVectorEnv):
    __doc__ = CartPendVectorEnv.__doc__ + "\n    Task: Balance (see `cartpend.envs.BalanceEnv`).\n"
    task_class = BalanceTask


class TrackVectorEnv(CartPendVectorEnv):
    __doc__ = CartPendVectorEnv.__doc__ + "\n    Task: Track (see `cartpend.envs.TrackEnv`).\n"
    task_class = TrackTask


class SwingUpVectorEnv(CartPendVectorEnv):
    __doc__ = CartPendVectorEnv.__doc__ + "\n    Task: SwingUp (see `cartpend.envs.SwingUpEnv`).\n"
    task_class = SwingUpTask
