"""The keywords of the cartpend environments: their names checked here, their
values in Rust.

Each keyword is a field of env-core's `EnvOptions` (`env-core/src/options.rs`):
the binding checks its Python type where it converts it, and
`TaskSpec::from_options` checks its value, naming the keyword in every error.
This module refuses the names a task does not take (a `TypeError` listing
those it does, from the same Rust list) and checks `render_mode`, the Python
envs' own keyword, so that the single, vector and rig envs accept the same
keywords with the same messages.
"""

from __future__ import annotations

from typing import Any

from cartpend import _core

RENDER_MODES = (None, "rgb_array", "human")


def task_spec(env_name: str, task: str, kwargs: dict) -> tuple["_core.TaskSpec", str | None]:
    """The Rust contract of an env of `task` from its keywords, and its render mode."""
    allowed = [*_core.option_names(task), "render_mode"]
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise TypeError(
            f"{env_name}: unknown keyword argument(s) {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    options = dict(kwargs)
    render_mode = options.pop("render_mode", None)
    if render_mode not in RENDER_MODES:
        raise ValueError(f'render_mode: must be None, "rgb_array" or "human", got {render_mode!r}')
    return _core.TaskSpec(task, **options), render_mode


def load_profile(profile: Any = None) -> "_core.Profile":
    """A `cartpend.Profile` from a built-in name or a path (one rule,
    `Profile.load`: a path ends in `.toml` or holds a `/`), a dict shaped
    like a profile file (or `{"base": NAME, ...overrides}`), or a Profile (a
    copy); None is `report-rig`."""
    return _core.load_profile(profile)


def make_batch(spec: "_core.TaskSpec", num_envs: int, seed: int, autoreset: str = "off") -> "_core.Batch":
    """`num_envs` envs of `spec` in Rust, env i seeded `seed + i`."""
    return _core.Batch(spec, num_envs, seed, autoreset)


class NotCopyable:
    """Mixin of the envs: pickling or copying one is refused with a clear error (issue 34: a
    bare "cannot pickle 'builtins.Batch' object"). Their state (the Rust batch, its random
    streams and filters, a rig session) lives outside Python and cannot be copied faithfully;
    a copy that silently restarted would be worse than none."""

    def __reduce_ex__(self, protocol):
        raise TypeError(
            f"{type(self).__name__}: cartpend environments cannot be pickled or copied (their state lives in Rust); "
            f"make a new one instead, e.g. gym.make(env.spec.id, **env.spec.kwargs), or pickle the function that "
            f"makes it (as SubprocVecEnv and Ray do)"
        )

    def __copy__(self):
        self.__reduce_ex__(2)

    def __deepcopy__(self, memo):
        self.__reduce_ex__(2)
