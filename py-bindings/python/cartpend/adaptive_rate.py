"""PPO's learning rate adapted to the policy's KL step, as rsl_rl does for legged_gym.

Why not a decaying schedule: a linear decay stretches with `--steps`, so the
same recipe at twice the steps spends its second half at rates its first
half never saw, and its final model is another one (2.4 M steps of the
classic recipe balanced 12/21 where 1.2 M balanced 21/21). A rate that
follows the size of each update does not know the step count: after every
update, when the mean approximate KL between the old and new policy is over
twice `desired_kl` the rate falls by `factor`, when it is under half of it
the rate rises by `factor`, within `[min_rate, max_rate]`. Massively
parallel PPO needs it too: with thousands of envs a rollout is a big, low
noise batch, and the best rate moves by 100x over a training.

The recipe says `learning_rate: {adaptive: 1.0e-3, desired_kl: 0.01}`
(`cartpend.recipes`); the rate in force is in the progress bar and each
evaluation's record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from stable_baselines3.common.callbacks import BaseCallback

#: Keys of a recipe's adaptive learning rate, with their meaning and allowed range.
KEYS = {
    "adaptive": ("starting rate", 1e-7, 1.0),
    "desired_kl": ("the KL an update should make", 1e-5, 1.0),
    "factor": ("the rate's step up or down", 1.01, 10.0),
    "min_rate": ("the lowest rate", 1e-9, 1.0),
    "max_rate": ("the highest rate", 1e-7, 1.0),
}


@dataclass
class AdaptiveRate:
    """A learning rate SB3 calls as a schedule (`rate(progress)`), set after each update from its KL."""

    rate: float
    desired_kl: float = 0.01
    factor: float = 1.5
    min_rate: float = 1e-5
    max_rate: float = 1e-2

    @classmethod
    def from_recipe(cls, spec: dict, name: str = "learning_rate") -> "AdaptiveRate":
        """From `{adaptive: X, desired_kl: ..., ...}`; every value checked and named."""
        unknown = sorted(set(spec) - set(KEYS))
        if unknown:
            raise ValueError(f"{name}.{unknown[0]}: unknown key; allowed: {', '.join(KEYS)}")
        for key, (what, lo, hi) in KEYS.items():
            v = spec.get(key)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
                raise ValueError(f"{name}.{key} ({what}): must be a number in [{lo:g}, {hi:g}], got {v!r}")
        if "adaptive" not in spec:
            raise ValueError(f"{name}: an adaptive rate needs 'adaptive: STARTING_RATE'")
        out = cls(rate=float(spec["adaptive"]), **{k: float(spec[k]) for k in KEYS if k != "adaptive" and k in spec})
        if not out.min_rate <= out.rate <= out.max_rate:
            raise ValueError(f"{name}.adaptive: the starting rate {out.rate:g} must lie in "
                             f"[min_rate, max_rate] = [{out.min_rate:g}, {out.max_rate:g}]")
        return out

    def __call__(self, _progress_remaining: float) -> float:
        return self.rate

    def update(self, approx_kl: float | None) -> None:
        """The rate for the next update, from the KL the last one made (None or NaN: unchanged)."""
        if approx_kl is None or not math.isfinite(approx_kl):
            return
        if approx_kl > 2.0 * self.desired_kl:
            self.rate = max(self.min_rate, self.rate / self.factor)
        elif approx_kl < 0.5 * self.desired_kl:
            self.rate = min(self.max_rate, self.rate * self.factor)


class AdaptRate(BaseCallback):
    """Feeds the KL of each PPO update to the model's `AdaptiveRate` before the next rollout.

    SB3 logs `train/approx_kl` at the end of `train()` and clears its logger
    only at the next dump, which comes after the next rollout; so at each
    rollout's start the value read is the last update's."""

    def __init__(self, rate: AdaptiveRate):
        super().__init__()
        self.rate = rate
        self._updates_seen = 0

    def _on_rollout_start(self) -> None:
        n = int(getattr(self.model, "_n_updates", 0))
        if n == self._updates_seen:
            return
        self._updates_seen = n
        self.rate.update(self.model.logger.name_to_value.get("train/approx_kl"))

    def _on_step(self) -> bool:
        return True
