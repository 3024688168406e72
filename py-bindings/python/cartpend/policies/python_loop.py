"""The Python loop: an SB3 model called from the 200 Hz rig loop, behind the exported pipeline.

`cartpend deploy --python-policy MODEL.zip` runs a model that cannot be
exported: the Rust loop calls `PythonPolicy` with each measured reading, and
it feeds the model what the env fed it in training (the angle wrapped, the
reading clipped and laid out, normalized by the VecNormalize statistics), and
scales its action to the amplifier command as the env does. Only the
"measured" observation is built here: every other option is computed by the
Rust loop's observer, which runs the exported file.
"""

from __future__ import annotations

import math

import numpy as np

from cartpend.policies import bundle
from cartpend.policies.export import env_spec

#: Observation options the Python fallback of `cartpend deploy` can build itself (the Rust
#: loop runs env-core's observer for every option but "state", which a rig cannot measure).
PYTHON_OBSERVATIONS = ("measured",)


def wrap_angle(a: float) -> float:
    """`env_core::sensors::wrap_angle`: to (-pi, pi], pi itself kept."""
    if -math.pi < a <= math.pi:
        return a
    w = (a + math.pi) % (2.0 * math.pi) - math.pi
    return math.pi if w == -math.pi else w


class PythonPolicy:
    """An SB3 model behind the same pipeline as the exported file, in numpy:
    `cartpend deploy --python-policy` calls it with each measured reading, so
    the model sees what it was trained on (wrapped, clipped, laid out, normalised by
    its VecNormalize statistics) and its action is scaled as the env does."""

    def __init__(self, pol: "bundle.Policy", spec: dict | None = None):
        spec = spec or env_spec(pol)
        o = spec["observation"]
        if "reference" in o:
            raise ValueError("--python-policy: Track's reference entries are written by the Rust loop only; "
                             "deploy the exported policy instead (without --python-policy)")
        if o["kind"] not in PYTHON_OBSERVATIONS:
            raise ValueError(f"--python-policy: observation {o['kind']!r} is computed by the Rust loop's observer only; "
                             f"deploy the exported policy instead (without --python-policy)")
        self.pol = pol
        self.trig = o["layout"] == "trig"
        self.bound = np.asarray(o["bound"], dtype=np.float64)
        self.low, self.high = (float(v[0]) for v in spec["action_box"])
        self.scale = spec["command"]["scale"]

    def observation(self, reading) -> np.ndarray:
        """The env's observation for a reading `[x, x_dot, theta, theta_dot]` (before normalisation)."""
        r = np.array(reading, dtype=np.float64)
        if self.trig:
            v = np.array([r[0], r[1], math.cos(r[2]), math.sin(r[2]), r[3]])
        else:  # the angle wrapped to -pi..pi, then clipped, as the Rust observer does
            v = r
            v[2] = wrap_angle(v[2])
        return np.clip(v, -self.bound, self.bound).astype(np.float32)

    def __call__(self, reading) -> float:
        a = self.pol.predict(self.observation(reading))  # normalised inside, as in training
        return float(np.clip(np.asarray(a).reshape(-1)[0], self.low, self.high)) * self.scale
