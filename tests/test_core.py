"""cartpend._core directly: conversions and errors at the Rust boundary (no panics)."""

import numpy as np
import pytest

from cartpend import _core


def batch(n=3, **kw):
    args = dict(observation="measured", layout="raw")
    args.update(kw)
    p = _core.Profile.builtin("report-rig")
    return _core.Batch(p, n, 0, [0, 0, -0.1, 0], [0, 0, 0.1, 0], [(0.5, 0.2)], -1.0, 1.0, 12.0, **args)


def buffers(n, width=4):
    return (np.zeros((n, width), np.float32), np.zeros((n, 4)), np.zeros(n, np.int64), np.zeros(n))


def test_profile_round_trip_and_accessors():
    p = _core.Profile.builtin("report-rig")
    assert _core.Profile.from_toml(p.to_toml()) == p
    q = p.copy()
    q.set("rig.cart_mass_kg", 1.5)
    assert q != p and p.get("rig.cart_mass_kg") == 1.3032
    q.actuation = "voltage"
    assert q.actuation == "voltage"
    with pytest.raises(ValueError, match="actuation: must be one of"):
        q.actuation = "hydraulic"
    assert _core.Profile.ideal().effects_on() == []
    assert [e["name"] for e in _core.catalog()] == _core.effect_names()
    assert any(r["key"] == "cart_mass_kg" and r["unit"] == "kg" for r in _core.rig_params())


def test_batch_step_writes_buffers_and_releases_the_gil_path():
    for n in (3, 200):  # below and above the parallel threshold
        b = batch(n)
        obs, state, steps, applied = buffers(n)
        b.step(np.full(n, 0.5), obs, state, steps, applied)
        assert np.all(steps == 1) and np.all(np.isfinite(obs)) and obs.dtype == np.float32
        b.step(np.full((n, 1), 0.5, np.float32), obs, state, steps, applied)
        assert np.allclose(applied, 6.0)  # 0.5 x 12 A, one period late
        assert state[0, 0] == b.state(0)[0]


def test_masked_step_leaves_inactive_envs():
    b = batch(4)
    obs, state, steps, applied = buffers(4)
    b.fill(obs, state, steps, applied)
    before = state.copy()
    b.step(np.zeros(4), obs, state, steps, applied, np.array([True, False, True, False]))
    assert list(steps) == [1, 0, 1, 0]
    assert np.array_equal(state[1], before[1]) and np.array_equal(state[3], before[3])
    with pytest.raises(ValueError, match="active: expected 4 flags, got 2"):
        b.step(np.zeros(4), obs, state, steps, applied, np.array([True, False]))


def test_bad_buffers_and_indices_are_python_errors():
    b = batch(3)
    obs, state, steps, applied = buffers(3)
    with pytest.raises(ValueError, match=r"obs: shape must be \(3, 4..8\)"):
        b.fill(np.zeros((3, 3), np.float32), state, steps, applied)
    with pytest.raises(ValueError, match="C-contiguous"):
        b.fill(np.zeros((4, 3), np.float32).T[:, :], state, steps, applied)
    with pytest.raises(TypeError):
        b.fill(np.zeros((3, 4), np.float64), state, steps, applied)  # wrong dtype
    with pytest.raises(ValueError, match=r"state, steps, applied: shapes must be"):
        b.fill(obs, np.zeros((3, 3)), steps, applied)
    for call in (lambda: b.state(3), lambda: b.reset_env(7), lambda: b.kick(3, 1.0), lambda: b.observation(5)):
        with pytest.raises(IndexError, match=r"env index \d: must be in \[0, 3\)"):
            call()
    # Issue 11: these named the actions ("action[2]: ...").
    with pytest.raises(ValueError, match=r"^delta_theta_dot_rad_s: must be a finite number, got NaN$"):
        b.kick(0, float("nan"))
    with pytest.raises(ValueError, match=r"^state\.x_dot_m_s: must be a finite number, got inf$"):
        b.set_state(0, [0.0, float("inf"), 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^state\.theta_rad: must be a finite number, got NaN$"):
        b.set_state(0, [0.0, 0.0, float("nan"), 0.0])
    with pytest.raises(ValueError, match="mask: expected 3 flags"):
        b.reset_where(np.array([True]))


def test_bad_constructor_arguments():
    p = _core.Profile.builtin("report-rig")
    z = [0.0] * 4
    with pytest.raises(ValueError, match="num_envs: must be at least 1"):
        _core.Batch(p, 0, 0, z, z, [], -1, 1, 12)
    with pytest.raises(ValueError, match="num_envs: must be at most 1000000"):
        _core.Batch(p, 10**12, 0, z, z, [], -1, 1, 12)
    with pytest.raises(ValueError, match=r"initial_state.theta_rad: must be a finite range with low <= high"):
        _core.Batch(p, 1, 0, [0, 0, 1, 0], z, [], -1, 1, 12)
    with pytest.raises(ValueError, match=r"kicks\[0\].time_s: must be >= 0 s"):
        _core.Batch(p, 1, 0, z, z, [(-1.0, 0.1)], -1, 1, 12)
    with pytest.raises(ValueError, match="action bounds"):
        _core.Batch(p, 1, 0, z, z, [], 1, -1, 12)
    with pytest.raises(ValueError, match="observation: must be"):
        _core.Batch(p, 1, 0, z, z, [], -1, 1, 12, "pixels")
    with pytest.raises(ValueError, match="layout: must be"):
        _core.Batch(p, 1, 0, z, z, [], -1, 1, 12, "measured", "polar")
    with pytest.raises(ValueError, match="obs_bound: expected 4 entries"):
        _core.Batch(p, 1, 0, z, z, [], -1, 1, 12, "measured", "raw", [1.0])


def test_step_one_only_for_a_batch_of_one_and_trig_layout():
    with pytest.raises(ValueError, match="only for a batch of one"):
        batch(2).step_one(np.zeros(1), 4)
    b = batch(1, observation="state", layout="trig")
    obs, x, xd, th, thd, steps, applied = b.step_one(np.zeros(1), 6)
    assert obs.shape == (6,) and obs[5] == 0.0 and steps == 1
    assert obs[2] == pytest.approx(np.cos(th), abs=1e-6) and obs[3] == pytest.approx(np.sin(th), abs=1e-6)
