"""Moved: `cartpend.policies` (issue 37). This alias stays until `cartpend.training` imports the
package; new code imports `cartpend.policies`."""

from cartpend.policies import (  # noqa: F401
    ALGOS,
    CONTRACT_KWARGS,
    META_KEYS,
    PRETRAINED,
    TASK_IDS,
    ObsNormalizer,
    Policy,
    algo_class,
    load,
    meta_path,
    pretrained_paths,
    read_meta,
    save,
)
