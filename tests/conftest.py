"""Shared fixtures of the Python tests (run by `make test`)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")  # "human" rendering without a display

import gymnasium as gym
import numpy as np
import pytest

import cartpend

ENV_IDS = list(cartpend.ENV_IDS)


@pytest.fixture(params=ENV_IDS)
def env_id(request):
    return request.param


def make_vec(env_id, num_envs, **kwargs):
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def random_actions(rng, n, steps):
    """Actions uniform in [-1, 1], float32, shape (steps, n, 1)."""
    return rng.uniform(-1.0, 1.0, size=(steps, n, 1)).astype(np.float32)
