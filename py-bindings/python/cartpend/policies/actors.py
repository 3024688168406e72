"""The actor protocol: what evaluation and the benchmark run, learned or designed alike.

An actor is anything with

    name: str                       the row's label
    env_kwargs() -> dict            the env keywords that show it what it acts on
                                    (actuation, observation option, ...)
    start(n) -> None                n runs begin side by side (one state each)
    predict(obs) -> actions         a batch of observations (n, width) to actions (n, 1)

and optionally

    check(env) -> None              a clear error when the env is not what it acts on
    observer_profile() -> Profile   the profile its deployed observer is built on, when it
                                    runs on a rig other than the one it learned on

`cartpend.evaluate.lockstep` and `run_episodes`, `cartpend.benchmark` and
training's evaluation callback call only these. `ControllerActor` is a designed
controller (Rust), `PolicyActor` a loaded policy (an SB3 bundle, or an exported file run in Rust);
`actor_for` makes one from what a user names.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from cartpend.policies import bundle, loader
from cartpend.policies.controllers import (
    LQR_BY_ACTUATION,
    RustPolicy,
    controller_task,
    is_controller_name,
)


@runtime_checkable
class Actor(Protocol):
    """What a runner needs of a controller (see the module doc for the optional hooks)."""

    name: str

    def env_kwargs(self) -> dict: ...

    def start(self, n: int) -> None: ...

    def predict(self, obs: np.ndarray) -> np.ndarray: ...


class ControllerActor:
    """A designed controller (the report's LQR, Track's LQI, SwingUp's energy swing-up), run in Rust,
    one controller state per run."""

    def __init__(self, name: str, actuation: str, profile=None):
        self.name = name
        self._p = RustPolicy(name, actuation=actuation, profile=profile)

    def env_kwargs(self) -> dict:
        return {"actuation": self._p.actuation, "observation": "measured"}

    def start(self, n: int) -> None:
        self._p.start(n)

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return self._p.predict(obs)[0]


class PolicyActor:
    """A loaded policy (`cartpend.policies.load`: an SB3 `Policy` or an `ExportedPolicy`): its
    deterministic actions, its contract checked against the env, its deployed observer's profile."""

    def __init__(self, policy):
        self.policy = policy
        self.name = f"{policy.meta['algo']}:{policy.name}"

    def env_kwargs(self) -> dict:
        return self.policy.env_kwargs()

    def observer_profile(self):
        """Its deployed observer's profile: the training one (see `cartpend.evaluate.run_episodes`)."""
        return self.policy.training_profile()

    def start(self, n: int) -> None:
        pass

    def check(self, env) -> None:
        cfg = getattr(getattr(env.unwrapped, "task", None), "spec", None)
        self.policy.check_env(env.observation_space, env.action_space, where=type(env.unwrapped).__name__,
                              command_range=getattr(cfg, "command_range", None),
                              amplifier_range=getattr(cfg, "command_limit", None))

    def predict(self, obs: np.ndarray) -> np.ndarray:
        return self.policy.predict(obs)


def env_id(task: str) -> str:
    """The gymnasium id of a task ("balance", "track", "swingup")."""
    return bundle.TASK_IDS[task]


def task_of(target: Any) -> str:
    """The task a controller name, a loaded policy or a `PolicyActor` is for ("balance" when it
    does not say)."""
    if isinstance(target, str) and is_controller_name(target):
        return controller_task(target)
    if isinstance(target, PolicyActor):
        target = target.policy
    env = (getattr(target, "meta", None) or {}).get("env_id")
    return next((task for task, i in bundle.TASK_IDS.items() if i == env), "balance")


def actor_for(target: Any, *, actuation: str | None = None, profile=None):
    """The actor of what a user names: a controller name ("lqr" is the drive's report LQR;
    the drive from `actuation`, else "voltage" when the name says so, else "current"), a path to
    a saved policy (MODEL.zip, or POLICY.json run in Rust), a loaded policy, or an actor itself.
    Returns `(actor, actuation)`."""
    if isinstance(target, (str, Path)) and not is_controller_name(target):
        target = loader.load(target)
    if isinstance(target, str):
        act = actuation or ("voltage" if "voltage" in target else "current")
        name = LQR_BY_ACTUATION[act] if target == "lqr" else target
        return ControllerActor(name, act, profile), act
    if isinstance(target, bundle.TrainedPolicy):
        return PolicyActor(target), target.actuation
    return target, target.env_kwargs()["actuation"]
