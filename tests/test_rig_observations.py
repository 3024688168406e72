"""Issue 10: every observation option through `cartpend.RigEnv` against the
virtual rig (`sim://`, on the simulated clock) is what the simulated env computes.

Two checks per option:

1. Always: each RigEnv row is exactly the row of the Rust observer (the
   simulated batch's own code, `_core.Observer`) fed the rig's measured
   readings (`info["reading"]`) and the commands sent. The simulated env's
   rows are that observer's rows for its readings
   (`test_observations.py::test_rust_observer_fed_the_readings_gives_the_envs_rows`).
2. When the run was clean (no late command, no missed deadline: the
   virtual rig then latches every command on time, see
   rig/src/virtual/), the rig's readings and rows equal the simulated
   env's on the same seed, initial state and actions, bit for bit, once the
   actions are coded as the rig's 16-bit set-point (`_as_the_rig_applies`:
   the simulator has no such DAC). This VM
   stalls (rig/README.md), so a run with a late command only gets check 1;
   nothing here asserts on time.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import cartpend
from cartpend import _core
from cartpend.policies import RustPolicy

TOLERANT = dict(max_misses=1000, sensor_timeout_periods=100, verbose=False)
INITIAL = [0.0, 0.0, 0.05, 0.0]
SEED = 7


def _rig_run(observation: str, tmp_path):
    """One 1 s episode of the report's LQR (on the measured reading) through RigEnv."""
    lqr = RustPolicy("lqr-current-deadzone")
    # sim://: the virtual rig on the simulated clock, so every run is clean (no late command)
    url = f"sim://?initial={','.join(map(str, INITIAL))}&assist=0.5&seed={SEED}"
    env = cartpend.RigEnv(url, "balance", log_dir=str(tmp_path), startup="none", episode_length_s=1.0,
                          observation=observation, history_length=3, **TOLERANT)
    obs, info = env.reset()
    rows, readings, actions, late = [obs], [info["reading"]], [], False
    first_t = info["t_s"]
    while True:
        a = lqr.predict(np.array(readings[-1], np.float32))[0]
        obs, _, term, trunc, info = env.step(a)
        assert env.observation_space.contains(obs)
        rows.append(obs), readings.append(info["reading"]), actions.append(a)
        late |= info["late"]
        if term or trunc:
            break
    stop = info["rig_stop"]
    cfg = env.task.spec
    env.close()
    clean = first_t == 0.0 and not late and stop["deadline_misses"] == 0 and stop["kind"] == "completed"
    return rows, readings, actions, cfg, clean


@pytest.mark.parametrize("observation", ["measured", "history", "estimate"])
def test_rig_rows_are_the_simulated_observers(observation, tmp_path):
    rows, readings, actions, cfg, clean = _rig_run(observation, tmp_path)
    assert len(actions) > 50
    # 1. The Rust observer on the rig's readings and the commands sent.
    o = _core.Observer(observation, cfg.layout, cfg.profile, cfg.command_limit, 3)
    o.reset(list(readings[0]))
    assert np.array_equal(rows[0], o.observation())
    for t in range(1, len(rows)):
        command = float(np.clip(np.float64(actions[t - 1][0]), cfg.action_low, cfg.action_high) * cfg.action_scale)
        o.update(list(readings[t]), command)
        assert np.array_equal(rows[t], o.observation()), t
    if observation == "measured":
        assert np.array_equal(rows[5], np.clip(readings[5], -o_bounds(cfg), o_bounds(cfg)).astype(np.float32))


def _as_the_rig_applies(action, cfg) -> np.ndarray:
    """The action as the rig's amplifier gets it: the host codes every
    command as a signed 16-bit set-point over +-limit (rig/src/convert.rs,
    `AmpCoding`), a step of limit/32767 (0.37 mA here). The simulator does
    not model that DAC; fed the raw action, the simulated env's angle
    reading left the rig's by one ADC step at period 60 (found here, first
    thought a noise draw out of step)."""
    limit = cfg.command_limit
    u = float(np.clip(float(action[0]) * limit, -limit, limit))
    return np.array([round(u / (limit / 32767)) * (limit / 32767) / limit], np.float32)


@pytest.mark.parametrize("observation", ["measured", "history", "estimate"])
def test_a_clean_rig_run_is_the_simulated_envs_reading_for_reading(observation, tmp_path):
    rows, readings, actions, cfg, clean = _rig_run(observation, tmp_path)
    assert clean and len(actions) > 50
    sim = gym.make("cartpend/Balance-v0", observation=observation, history_length=3,
                   initial_state=(INITIAL, INITIAL), kicks=[]).unwrapped
    obs, _ = sim.reset(seed=SEED)
    assert np.array_equal(obs, rows[0])
    for t, a in enumerate(actions):
        obs, *_ = sim.step(_as_the_rig_applies(a, cfg))
        assert np.array_equal(sim.reading, np.array(readings[t + 1])), t
        if observation == "measured":
            assert np.array_equal(obs, rows[t + 1]), t


def o_bounds(cfg) -> np.ndarray:
    return np.array(_core.Observer("measured", cfg.layout, cfg.profile, cfg.command_limit).bounds)


def test_rig_env_refuses_the_true_state(tmp_path):
    with pytest.raises(TypeError, match='observation must be "measured", "history" or "estimate"'):
        cartpend.RigEnv("udp://127.0.0.1:9", log_dir=str(tmp_path), observation="state")
    with pytest.raises(ValueError, match=r"history_length: must be an int in \[1, 1000\]"):
        cartpend.RigEnv("udp://127.0.0.1:9", log_dir=str(tmp_path), observation="history", history_length=0)
    env = cartpend.RigEnv("udp://127.0.0.1:9", "swingup", log_dir=str(tmp_path), observation="history", history_length=2)
    assert env.observation_space == gym.make("cartpend/SwingUp-v0", observation="history", history_length=2).observation_space
    env.close()


FRICTION_50 = {"stiction": {"breakaway_n": 8.57}, "coulomb": {"coulomb_n": 7.935}, "viscous": {"rail_viscous_n_s_per_m": 7.70}}


def test_on_a_rig_unlike_the_profile_the_simulated_estimate_needs_the_deployed_observers_profile(tmp_path):
    """A rig with 50 % more rail friction than report-rig, run through RigEnv on report-rig (the
    deployed observer knows only the nominal profile). The simulated env of that rig predicts the
    rig's estimate rows only with `observer_profile="report-rig"`; by default its estimator knows
    the rig's true friction, which no deployed observer does."""
    lqr = RustPolicy("lqr-current-deadzone")
    sets = "&".join(f"set=effects.{e}.{k}:{v}" for e, kv in FRICTION_50.items() for k, v in kv.items())
    url = f"sim://?initial={','.join(map(str, INITIAL))}&assist=0.5&seed={SEED}&{sets}"
    env = cartpend.RigEnv(url, "balance", log_dir=str(tmp_path), startup="none", episode_length_s=1.0,
                          observation="estimate", **TOLERANT)
    obs, info = env.reset()
    rows, readings, actions, late = [obs], [info["reading"]], [], False
    while True:
        a = lqr.predict(np.array(readings[-1], np.float32))[0]
        obs, _, term, trunc, info = env.step(a)
        rows.append(obs), readings.append(info["reading"]), actions.append(a)
        late |= info["late"]
        if term or trunc:
            break
    cfg = env.task.spec
    env.close()
    assert not late and len(actions) > 50
    rig_profile = {"base": "report-rig", "effects": FRICTION_50}

    def sim_rows(**kw):
        sim = gym.make("cartpend/Balance-v0", observation="estimate", profile=rig_profile,
                       initial_state=(INITIAL, INITIAL), kicks=[], **kw).unwrapped
        out = [sim.reset(seed=SEED)[0]]
        for t, a in enumerate(actions):
            out.append(sim.step(_as_the_rig_applies(a, cfg))[0])
            assert np.array_equal(sim.reading, np.array(readings[t + 1])), t  # the same rig, reading for reading
        return np.array(out)

    deployed = np.max(np.abs(sim_rows(observer_profile="report-rig") - np.array(rows)))
    knowing = np.max(np.abs(sim_rows() - np.array(rows)))
    assert deployed < 1e-4, deployed
    assert knowing > 100 * max(deployed, 1e-6), (knowing, deployed)
