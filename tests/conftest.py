"""Shared fixtures of the Python tests (run by `make test`)."""

import contextlib
import os
import socket
import subprocess

os.environ.setdefault("MPLBACKEND", "Agg")  # "human" rendering without a display

import gymnasium as gym
import numpy as np
import pytest

import cartpend

ENV_IDS = list(cartpend.ENV_IDS)


def _session_key() -> None:
    """One rig key for the whole test run, outside the user's home: the
    virtual rigs the tests start and their hosts (`cartpend deploy`,
    `RigEnv`) find it through $CARTPEND_RIG_KEY, which they inherit."""
    import tempfile

    from cartpend.cli._forward import find_tool

    path = os.path.join(tempfile.mkdtemp(prefix="cartpend-test-key-"), "rig.key")
    subprocess.run([find_tool("cartpend-rig"), "keygen", "--out", path], check=True, capture_output=True)
    os.environ["CARTPEND_RIG_KEY"] = path


_session_key()


@pytest.fixture(params=ENV_IDS)
def env_id(request):
    return request.param


def make_vec(env_id, num_envs, **kwargs):
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def random_actions(rng, n, steps):
    """Actions uniform in [-1, 1], float32, shape (steps, n, 1)."""
    return rng.uniform(-1.0, 1.0, size=(steps, n, 1)).astype(np.float32)


@contextlib.contextmanager
def serve_virtual_rig(*args: str):
    """`cartpend-rig virtual-rig` on a free loopback port for one rig episode
    (extra command-line `args`); yields its `udp://` address."""
    from cartpend.cli._forward import find_tool

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [find_tool("cartpend-rig"), "virtual-rig", "--udp", f"127.0.0.1:{port}", "--episodes", "1", "--idle-timeout", "20", *args],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    # It listens once it says so (the console script takes a moment to start the extension).
    first = proc.stdout.readline()
    assert f"udp://127.0.0.1:{port}" in first, first + proc.stdout.read()
    try:
        yield f"udp://127.0.0.1:{port}"
    finally:
        try:
            proc.wait(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
