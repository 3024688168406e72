"""What made a model: library versions, the code's git commit and the thread counts.

A trained model is reproducible only on the code and libraries that made
it: the same command and seed give the same parameters on the same machine,
versions and thread counts (`tests/test_training.py` trains twice and
compares bit for bit), and not necessarily on others. So MODEL.json records
them, and a row of `docs/baselines.md` can be traced to the commit that made
it. `git_commit` is read from the checkout the package was imported from; an
installed wheel has none and records `null`.
"""

from __future__ import annotations

import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import numpy as np

import cartpend

#: Packages whose versions decide a training's numbers.
PACKAGES = ("torch", "stable_baselines3", "sb3_contrib", "gymnasium", "numpy")


def _version(name: str) -> str | None:
    try:
        return metadata.version(name.replace("_", "-"))
    except metadata.PackageNotFoundError:
        return None


def git_commit(where: Path | None = None) -> dict:
    """`{"commit": sha or None, "dirty": bool or None}` of the checkout holding `where` (the package)."""
    where = Path(where or Path(cartpend.__file__).parent)
    try:
        sha = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=10, check=True).stdout
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": sha or None, "dirty": bool(status.strip())}


def threads() -> dict:
    """The thread counts a training ran with: torch's intra- and inter-op pools, and the env batch's
    rayon pool (RAYON_NUM_THREADS, else one per core)."""
    import torch  # the [sb3] extra: a torch-free install imports this module for its versions

    rayon = os.environ.get("RAYON_NUM_THREADS")
    return {
        "torch_intra_op": torch.get_num_threads(),
        "torch_inter_op": torch.get_num_interop_threads(),
        "env_rayon": int(rayon) if rayon and rayon.isdigit() else os.cpu_count(),
        "cpu_count": os.cpu_count(),
    }


def record() -> dict:
    """The provenance block of MODEL.json."""
    return {
        "cartpend": cartpend.__version__,
        **git_commit(),
        "versions": {name: _version(name) for name in PACKAGES},
        "python": platform.python_version(),
        "machine": f"{platform.system()} {platform.machine()}",
        "numpy_blas": _blas(),
        "threads": threads(),
    }


def _blas() -> str | None:
    """The BLAS numpy uses (torch's own is in its version string)."""
    try:
        cfg = np.show_config(mode="dicts")
        return (cfg.get("Build Dependencies", {}).get("blas", {}) or {}).get("name")
    except (TypeError, AttributeError):  # pragma: no cover - older numpy
        return None
