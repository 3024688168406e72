"""Issue 10: the observation options (measured, state, history, estimate) in
the single, vector and SB3 envs; the termination cause in `info`."""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cartpend
from cartpend import _core
from conftest import ENV_IDS, make_vec, random_actions
from test_vector import KW, N, SEED, run_singles

OPTIONS = ["measured", "state", "history", "estimate"]


@pytest.mark.parametrize("observation", OPTIONS)
def test_gymnasium_and_sb3_check_env(env_id, observation):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, observation=observation, history_length=3)
        check_env(env.unwrapped)
        sb3_check_env(gym.make(env_id, observation=observation).unwrapped, warn=True)


@pytest.mark.parametrize(
    "env_id, observation, k, width",
    [
        ("cartpend/Balance-v0", "history", 4, 4 * 4 + 4),
        ("cartpend/Balance-v0", "history", 1, 5),
        ("cartpend/Track-v0", "history", 2, 2 * 4 + 2 + 2),  # x_ref and its rate
        ("cartpend/SwingUp-v0", "history", 3, 3 * 5 + 3),
        ("cartpend/Balance-v0", "estimate", 4, 4),
        ("cartpend/SwingUp-v0", "estimate", 4, 5),
    ],
)
def test_shapes_and_bounds(env_id, observation, k, width):
    env = gym.make(env_id, observation=observation, history_length=k)
    space = env.observation_space
    assert space.shape == (width,)
    v = make_vec(env_id, 2, observation=observation, history_length=k)
    assert v.single_observation_space == space
    if observation == "history":
        lw = 5 if env_id == "cartpend/SwingUp-v0" else 4
        reading_high = space.high[:lw]
        assert np.array_equal(space.high[lw : 2 * lw], reading_high) or k == 1
        assert np.all(space.high[k * lw : k * lw + k] == 1.0)  # commands as a fraction of the range
    assert np.array_equal(space.low, -space.high)


@pytest.mark.parametrize("observation", OPTIONS)
@pytest.mark.parametrize("env_id", ["cartpend/Balance-v0", "cartpend/SwingUp-v0"])
def test_vector_env_i_equals_a_lone_env(env_id, observation):
    actions = random_actions(np.random.default_rng(3), N, 150)
    kw = dict(observation=observation, history_length=3)
    first, singles = run_singles(env_id, actions, "next_step", **kw)  # short episodes (KW): several resets
    v = make_vec(env_id, N, **KW, **kw)
    obs, _ = v.reset(seed=SEED)
    assert np.array_equal(obs, first)
    for k, a in enumerate(actions):
        obs, *_ = v.step(a)
        assert np.array_equal(obs, singles[k][0]), (observation, k)


def _drive(env, actions, seed):
    """Steps `env` from `reset(seed)`; returns rows, readings (float64) and
    the commands sent (A or V, clipped), one per step."""
    obs, _ = env.reset(seed=seed)
    rows, readings, commands = [obs], [env.unwrapped.reading], []
    cfg = env.unwrapped.task.spec
    for a in actions:
        obs, _, term, trunc, _ = env.step(a)
        rows.append(obs)
        readings.append(env.unwrapped.reading)
        commands.append(float(np.clip(np.float64(a[0]), cfg.action_low, cfg.action_high) * cfg.action_scale))
        if term or trunc:
            break
    return rows, readings, commands


@pytest.mark.parametrize("action_units", ["normalized", "physical"])
def test_history_is_the_shifted_readings_and_commands(action_units):
    rng = np.random.default_rng(5)
    scale = 1.0 if action_units == "normalized" else 12.0
    actions = rng.uniform(-1.3, 1.3, (60, 1)).astype(np.float32) * scale
    k = 3
    hist = gym.make("cartpend/Balance-v0", observation="history", history_length=k, action_units=action_units)
    meas = gym.make("cartpend/Balance-v0", action_units=action_units)
    rows, _, commands = _drive(hist, actions, 9)
    mrows, _, _ = _drive(meas, actions, 9)
    assert len(rows) > 20
    for t, row in enumerate(rows):
        for j in range(k):
            # the measured row j periods ago (the reset row before the start)
            assert np.array_equal(row[4 * j : 4 * j + 4], mrows[max(t - j, 0)]), (t, j)
            sent = commands[t - 1 - j] / 12.0 if t - 1 - j >= 0 else 0.0
            assert row[4 * k + j] == np.float32(np.clip(sent, -1, 1)), (t, j)


@pytest.mark.parametrize("observation", ["history", "estimate"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rust_observer_fed_the_readings_gives_the_envs_rows(env_id, observation):
    """`_core.Observer` (what RigEnv runs) fed the measured readings and the
    commands sent reproduces the simulated env's rows exactly."""
    env = gym.make(env_id, observation=observation, history_length=5)
    actions = np.random.default_rng(2).uniform(-1, 1, (200, 1)).astype(np.float32)
    rows, readings, commands = _drive(env, actions, 4)
    cfg = env.unwrapped.task.spec
    o = _core.Observer(observation, cfg.layout, cfg.profile, cfg.command_limit, 5)
    o.reset(list(readings[0]))
    w = o.width
    assert np.array_equal(o.observation(), rows[0][:w])
    for t in range(1, len(rows)):
        o.update(list(readings[t]), commands[t - 1])
        assert np.array_equal(o.observation(), rows[t][:w]), t


def test_estimate_is_closer_to_the_true_velocities_than_the_reading():
    """The report's LQR on the measured reading, kicks on; the estimate rides along."""
    from cartpend.policies import RustPolicy

    lqr = RustPolicy("lqr-current-deadzone")
    est = gym.make("cartpend/Balance-v0", observation="estimate", initial_state="report").unwrapped
    est.reset(seed=1)
    err_m, err_e = [], []
    for _ in range(1500):
        a = lqr.predict(est.reading.astype(np.float32))[0]
        obs, _, term, trunc, _ = est.step(a)
        s = est.state
        err_m.append(est.reading[[1, 3]] - s[[1, 3]])
        err_e.append(obs[[1, 3]].astype(np.float64) - s[[1, 3]])
        assert not term, "the LQR fell"
    rms_m = np.sqrt(np.mean(np.square(err_m), axis=0))
    rms_e = np.sqrt(np.mean(np.square(err_e), axis=0))
    assert np.all(rms_m / rms_e > 3.0), (rms_m, rms_e)


@pytest.mark.parametrize(
    "value, error, match",
    [
        (0, ValueError, r"history_length: must be an int in \[1, 1000\], got 0"),
        (-2, ValueError, r"history_length: must be an int in \[1, 1000\], got -2"),
        (1001, ValueError, r"history_length: must be an int in \[1, 1000\]"),
        (2.0, TypeError, r"history_length: must be an int, got float"),
        (float("nan"), TypeError, r"history_length: must be an int, got float"),
        (True, TypeError, r"history_length: must be an int, got bool"),
        ("4", TypeError, r"history_length: must be an int"),
    ],
)
def test_bad_history_length_is_named(value, error, match):
    with pytest.raises(error, match=match):
        gym.make("cartpend/Balance-v0", observation="history", history_length=value)
    with pytest.raises(error, match=match):
        make_vec("cartpend/Balance-v0", 2, observation="history", history_length=value)


def test_numpy_history_length_and_bad_observation():
    assert gym.make("cartpend/Balance-v0", observation="history", history_length=np.int64(2)).observation_space.shape == (10,)
    with pytest.raises(ValueError, match='observation: must be "measured", "state", "history" or "estimate", got "pixels"'):
        gym.make("cartpend/Balance-v0", observation="pixels")
    with pytest.raises(ValueError, match=r"history_length: must be an int in \[1, 1000\], got 0"):
        _core.Observer("history", "raw", _core.Profile.builtin("report-rig"), 12.0, 0)
    with pytest.raises(ValueError, match="command_limit: must be finite and > 0"):
        _core.Observer("measured", "raw", _core.Profile.builtin("report-rig"), math.nan)
    o = _core.Observer("estimate", "raw", _core.Profile.builtin("report-rig"), 12.0)
    with pytest.raises(ValueError, match=r"reading\[2\]: must be a finite number"):
        o.reset([0.0, 0.0, math.inf, 0.0])
    with pytest.raises(ValueError, match="command: must be a finite number"):
        o.update([0.0, 0.0, 0.0, 0.0], math.nan)


# ---------------------------------------------------------------- termination cause


def test_single_env_info_names_the_termination_cause():
    env = gym.make("cartpend/Balance-v0", kicks=[])
    env.reset(seed=0)
    info = {}
    for _ in range(2000):
        _, _, term, trunc, info = env.step(np.array([0.6], np.float32))
        if term or trunc:
            break
        assert info == {}
    assert term and info["termination"] in ("angle", "soft_limit")
    theta = env.unwrapped.state[2]
    assert info["termination"] == ("angle" if abs(theta) > 0.5 else "soft_limit")

    swing = gym.make("cartpend/SwingUp-v0")
    swing.reset(seed=0)
    for _ in range(2000):
        _, _, term, trunc, info = swing.step(np.array([1.0], np.float32))
        if term or trunc:
            break
    assert term and info["termination"] == "soft_limit"

    short = gym.make("cartpend/Balance-v0", episode_length_s=0.025, initial_state="report")  # 5 periods
    short.reset(seed=0)
    for _ in range(5):
        _, _, term, trunc, info = short.step(np.zeros(1, np.float32))
    assert trunc and not term and info["termination"] == "time_limit"


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_vector_env_info_names_the_termination_cause(mode):
    v = make_vec("cartpend/Balance-v0", 4, autoreset_mode=mode, max_episode_steps=50, kicks=[])
    v.reset(seed=0)
    actions = np.array([[1.0], [-1.0], [0.0], [0.0]], np.float32)
    seen = set()
    for _ in range(60):
        _, _, term, trunc, infos = v.step(actions)
        done = term | trunc
        if done.any():
            assert np.array_equal(infos["_termination"], done)
            for i in np.flatnonzero(done):
                cause = infos["termination"][i]
                assert cause == ("time_limit" if not term[i] else cause)
                assert cause in ("angle", "soft_limit", "time_limit")
                seen.add(cause)
            assert all(infos["termination"][i] is None for i in np.flatnonzero(~done))
        else:
            assert "termination" not in infos
    assert "time_limit" in seen and ({"angle", "soft_limit"} & seen)


def test_sb3_infos_carry_the_termination_cause():
    import cartpend.sb3

    venv = cartpend.sb3.make_vec_env("cartpend/Balance-v0", n_envs=2, seed=0, max_episode_steps=20, kicks=[])
    venv.reset()
    for _ in range(20):
        venv.step_async(np.zeros((2, 1), np.float32))
        _, _, dones, infos = venv.step_wait()
    assert dones.all() and all(i["termination"] == "time_limit" for i in infos)
