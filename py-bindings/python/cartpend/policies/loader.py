"""A policy file of either kind, by its path: MODEL.zip (a trained SB3 bundle) or POLICY.json
(its exported actor, run in Rust with neither torch nor stable-baselines3)."""

from __future__ import annotations

from pathlib import Path

from cartpend.policies import bundle, exported
from cartpend.policies.export import default_out_path


def load(path: str | Path):
    """MODEL.zip as a `Policy` (needs the `[sb3]` extra), POLICY.json as an `ExportedPolicy`."""
    if exported.is_exported_file(path):
        return exported.ExportedPolicy(path)
    return bundle.load(path)


def read_meta(path: str | Path) -> dict:
    """What the policy was trained on, for either kind of file (no model is loaded)."""
    if exported.is_exported_file(path):
        return exported.read_meta(path)
    return bundle.read_meta(path)


def pretrained_paths(task: str | None = None, *, exported_files: bool = False) -> list[Path]:
    """The policies shipped with the package (each with its MODEL.json: command, seed, metrics),
    all of them or those of one `task`; with `exported_files`, their exported files (what the rig
    loop runs: no torch needed)."""
    paths = sorted(p for p in bundle.PRETRAINED.glob("*.zip") if not p.stem.endswith(".best"))
    paths = [p for p in paths if task is None or bundle.read_meta(p).get("task") == task]
    return [default_out_path(p) for p in paths] if exported_files else paths
