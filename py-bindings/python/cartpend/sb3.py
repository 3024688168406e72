"""A stable-baselines3 `VecEnv` over the Rust batch.

    from stable_baselines3 import PPO
    import cartpend.sb3
    venv = cartpend.sb3.make_vec_env("cartpend/Balance-v0", n_envs=16, seed=0)
    PPO("MlpPolicy", venv).learn(100_000)

It wraps the same `cartpend.vector` environment in same-step autoreset, the
convention SB3 expects: when an environment finishes, `dones[i]` is True,
the returned observation is the reset one and `infos[i]["terminal_observation"]`
holds the last one; `infos[i]["TimeLimit.truncated"]` tells a time-out from
a termination, and `infos[i]["episode"]` = `{"r": return, "l": length, "t": wall time}`
as SB3's `Monitor` would give (so `rollout/ep_rew_mean` is logged).
"""

from __future__ import annotations

from typing import Any, Sequence

import time

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as e:  # pragma: no cover - optional dependency
    raise ImportError('cartpend.sb3 needs stable-baselines3: pip install "cartpend[sb3]"') from e

from cartpend.vector import BalanceVectorEnv, CartPendVectorEnv, SwingUpVectorEnv, TrackVectorEnv

_BY_ID = {
    "cartpend/Balance-v0": BalanceVectorEnv,
    "cartpend/Track-v0": TrackVectorEnv,
    "cartpend/SwingUp-v0": SwingUpVectorEnv,
}


class CartPendVecEnv(VecEnv):
    """SB3 `VecEnv` over a `CartPendVectorEnv` in same-step autoreset."""

    def __init__(self, venv: CartPendVectorEnv):
        if venv.autoreset_mode is not AutoresetMode.SAME_STEP:
            raise ValueError("CartPendVecEnv needs a vector env with autoreset_mode='same_step'")
        self.venv = venv
        self.render_mode = venv.render_mode
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None
        self._ep_return = np.zeros(venv.num_envs, dtype=np.float64)
        self._ep_length = np.zeros(venv.num_envs, dtype=np.int64)
        self._t0 = time.time()

    def reset(self):
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None
        self._ep_return[:] = 0.0
        self._ep_length[:] = 0
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        self._ep_return += rewards
        self._ep_length += 1
        out = [{} for _ in range(self.num_envs)]
        if "final_obs" in infos:
            final = infos["final_obs"]
            t = round(time.time() - self._t0, 6)
            for i in np.flatnonzero(dones):
                out[i] = {
                    "terminal_observation": final[i],
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    "termination": infos["termination"][i],
                    "episode": {"r": float(self._ep_return[i]), "l": int(self._ep_length[i]), "t": t},
                }
            self._ep_return[dones] = 0.0
            self._ep_length[dones] = 0
        return obs, rewards.astype(np.float32), dones, out

    @property
    def episode_steps(self) -> int:
        """The task's episode length in control periods (its time limit)."""
        return int(self.venv.task.spec.max_steps)

    def reset_where(self, mask: np.ndarray) -> np.ndarray:
        """Resets the envs where the bool array `mask` is True (each continuing its own stream) and
        returns every env's observation; a learner uses it to spread the envs' episodes."""
        mask = np.asarray(mask, dtype=bool)
        obs, _ = self.venv.reset(options={"reset_mask": mask})
        self._ep_return[mask] = 0.0
        self._ep_length[mask] = 0
        return obs

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        """Seeds the next reset: environment i gets seed + i."""
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self.venv.render()]

    def render(self, mode: str | None = None):
        return self.venv.render()

    def _indices_list(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        if isinstance(indices, int):
            return [indices]
        return list(indices)

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices_list(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._indices_list(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices_list(indices)]


def make_vec_env(env_id: str = "cartpend/Balance-v0", n_envs: int = 8, seed: int | None = None, **kwargs: Any) -> CartPendVecEnv:
    """An SB3 `VecEnv` of `n_envs` rigs of `env_id` (keywords as the environment's)."""
    try:
        cls = _BY_ID[env_id]
    except KeyError:
        raise ValueError(f"env_id: must be one of {', '.join(_BY_ID)}, got {env_id!r}") from None
    if "autoreset_mode" in kwargs:
        raise TypeError("autoreset_mode: SB3 needs same-step autoreset; do not pass it")
    venv = CartPendVecEnv(cls(num_envs=n_envs, autoreset_mode="same_step", **kwargs))
    if seed is not None:
        venv.seed(seed)
    return venv
