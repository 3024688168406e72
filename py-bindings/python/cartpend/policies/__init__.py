"""Policies: trained ones on disk, the designed controllers, export to Rust, and the actors that run them.

One package for what a controller is, whoever made it:

* `bundle`: a trained policy on disk (MODEL.zip, MODEL.json, its VecNormalize
  statistics) loaded as a `Policy`;
* `controllers`: the designed controllers (the report's LQR, the tracking LQI, the
  energy swing-up) as `RustPolicy`, with the tables of which one each task and drive
  is compared with;
* `export`: a policy's actor as the JSON file the Rust rig loop evaluates;
* `exported`: that file as an `ExportedPolicy`, run by the Rust MLP (no torch);
* `loader`: `load` and `read_meta` for either kind of file, and the shipped policies
  (`pretrained_paths`, with their exported files);
* `python_loop`: a model called from the rig loop through Python (`--python-policy`);
* `actors`: the protocol evaluation and the benchmark run (`Actor`, `ControllerActor`,
  `PolicyActor`, `actor_for`).

Modules import downward only: `bundle` and `controllers` at the bottom, then
`export`, `exported`, `loader`, and `python_loop` and `actors` on top. Nothing here imports the evaluation, the
benchmark or training, which build on it. Torch and stable-baselines3 (the `[sb3]`
extra) are imported only where a model is read.
"""

from __future__ import annotations

from cartpend.policies.actors import Actor, ControllerActor, PolicyActor, actor_for, env_id, task_of
from cartpend.policies.bundle import (
    ALGOS,
    CONTRACT_KWARGS,
    META_KEYS,
    PRETRAINED,
    TASK_IDS,
    ObsNormalizer,
    Policy,
    TrainedPolicy,
    algo_class,
    meta_path,
    save,
)
from cartpend.policies.controllers import (
    LQI_BY_ACTUATION,
    LQR_BY_ACTUATION,
    PEER_BY_TASK,
    SWINGUP_BY_ACTUATION,
    RustPolicy,
    controller_names,
    controller_task,
    is_controller_name,
    is_swingup_controller,
    lqr_design,
    peer_name,
)
from cartpend.policies.export import FORMAT, VERSION, default_out_path, export_policy
from cartpend.policies.exported import ExportedPolicy, is_exported_file
from cartpend.policies.loader import load, pretrained_paths, read_meta
from cartpend.policies.python_loop import PYTHON_OBSERVATIONS, PythonPolicy, wrap_angle

__all__ = [
    "ALGOS", "CONTRACT_KWARGS", "FORMAT", "LQI_BY_ACTUATION", "LQR_BY_ACTUATION", "META_KEYS", "PEER_BY_TASK",
    "PRETRAINED", "PYTHON_OBSERVATIONS", "SWINGUP_BY_ACTUATION", "TASK_IDS", "VERSION", "Actor", "ControllerActor", "ExportedPolicy", "ObsNormalizer",
    "Policy", "PolicyActor", "TrainedPolicy", "PythonPolicy", "RustPolicy", "actor_for", "algo_class", "controller_names",
    "controller_task", "default_out_path", "env_id", "export_policy", "is_controller_name", "is_exported_file", "is_swingup_controller",
    "load", "lqr_design", "meta_path", "peer_name", "pretrained_paths", "read_meta", "save", "task_of", "wrap_angle",
]
