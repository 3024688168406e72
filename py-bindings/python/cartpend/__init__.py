"""cartpend: gymnasium environments of the report's cart-pendulum rig.

`import cartpend` registers with gymnasium:

* `cartpend/Balance-v0`: keep the pendulum up and the cart centred, recover from kicks;
* `cartpend/Track-v0`: balance while the cart follows a reference trajectory;
* `cartpend/SwingUp-v0`: swing up from hanging within the +-0.5 m rail and balance.

Each has a `vector_entry_point`: `gymnasium.make_vec(id, num_envs=N,
vectorization_mode="vector_entry_point")` steps N rigs in one Rust call.
`cartpend.sb3.make_vec_env` gives a stable-baselines3 `VecEnv` over the same batch.
`cartpend.RigEnv(rig="udp://...", task="balance")` (also `gymnasium.make(
"cartpend/Rig-v0", rig=..., task=...)`) is the same task on a real rig (or
`cartpend virtual-rig`), with the same spaces.
The environments' docstrings (`help(cartpend.envs.BalanceEnv)`) are their cards.
"""

from __future__ import annotations

import importlib

import gymnasium as gym

from cartpend import _core
from cartpend._core import Profile
from cartpend._config import load_profile
from cartpend.rig_env import RigEnv

__version__ = "0.1.0"

#: (id, single entry point, vector entry point)
ENV_IDS = {
    "cartpend/Balance-v0": ("cartpend.envs:BalanceEnv", "cartpend.vector:BalanceVectorEnv"),
    "cartpend/Track-v0": ("cartpend.envs:TrackEnv", "cartpend.vector:TrackVectorEnv"),
    "cartpend/SwingUp-v0": ("cartpend.envs:SwingUpEnv", "cartpend.vector:SwingUpVectorEnv"),
}


#: The same tasks on a real rig (or the virtual one): `gymnasium.make(RIG_ENV_ID, rig=URL, task=...)`.
RIG_ENV_ID = "cartpend/Rig-v0"


def _register() -> None:
    for env_id, (entry, vector_entry) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry, vector_entry_point=vector_entry)
    if RIG_ENV_ID not in gym.registry:
        # No step limit of gymnasium's: the rig's loop ends the episode on its own clock.
        gym.register(id=RIG_ENV_ID, entry_point="cartpend.rig_env:RigEnv")


def effects() -> list[dict]:
    """The effect catalog: name, stage, summary and params (key, unit, default, min, max) of each."""
    return _core.catalog()


def effect_names() -> list[str]:
    """Names of the catalog's effects, in order."""
    return _core.effect_names()


def builtin_profiles() -> list[str]:
    return _core.Profile.builtin_names()


#: Submodules `cartpend.NAME` reaches after a bare `import cartpend` (imported on first use:
#: `sb3` needs stable-baselines3, the `[sb3]` extra).
_ON_FIRST_USE = ("sb3", "policies", "evaluate", "benchmark")


def __getattr__(name: str):
    if name in _ON_FIRST_USE:
        return importlib.import_module(f"cartpend.{name}")
    raise AttributeError(f"module 'cartpend' has no attribute {name!r}")


_register()

__all__ = ["ENV_IDS", "RIG_ENV_ID", "Profile", "RigEnv", "builtin_profiles", "effect_names", "effects", "load_profile"]
