"""The optional extras of the wheel, and the error that names the one a command needs.

The core install (`pip install cartpend-*.whl`) has numpy, gymnasium and tqdm: the envs,
the designed controllers, exported policies (`POLICY.json`, run in Rust), evaluation,
the benchmark's tables, the rig tools and sysid. The rest is an extra:

    [sb3]    stable-baselines3, sb3-contrib, torch, pyyaml: training, MODEL.zip, export
    [bench]  matplotlib: the benchmark's figures, render_mode="human"
    [ray]    ray: `cartpend bench --backend ray`
    [all]    all three; [test] the test suite's
"""

from __future__ import annotations

import importlib.util

#: extra -> (the module that tells it is installed, what it brings)
EXTRAS = {
    "sb3": ("stable_baselines3", "torch and stable-baselines3"),
    "bench": ("matplotlib", "matplotlib"),
    "ray": ("ray", "ray"),
}


def installed(extra: str) -> bool:
    """Whether the extra's packages import here."""
    return importlib.util.find_spec(EXTRAS[extra][0]) is not None


def require(extra: str, purpose: str) -> None:
    """A ValueError naming the extra when it is not installed: `purpose` says what needs it."""
    if not installed(extra):
        raise ValueError(f'{purpose} needs {EXTRAS[extra][1]}: pip install "cartpend[{extra}]"')
