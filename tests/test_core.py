"""cartpend._core directly: conversions and errors at the Rust boundary (no panics)."""

import numpy as np
import pytest

from cartpend import _core


def spec(task="balance", profile=None, **kw):
    """A TaskSpec from env keywords (`initial_low` / `initial_high` stand for `initial_state`)."""
    low, high = kw.pop("initial_low", [0, 0, -0.1, 0]), kw.pop("initial_high", [0, 0, 0.1, 0])
    args = dict(max_episode_steps=kw.pop("max_steps", 2000), initial_state=(low, high), kicks=[(0.5, 0.2)])
    args.update(kw)
    return _core.TaskSpec(task, profile=profile, **args)


def batch(n=3, task="balance", autoreset="off", **kw):
    return _core.Batch(spec(task, **kw), n, 0, autoreset)


def buffers(n, width=4):
    """obs, reward, terminated, truncated, cause."""
    return (np.zeros((n, width), np.float32), np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), np.zeros(n, np.uint8))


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
        obs, rew, term, trunc, cause = buffers(n)
        b.step(np.full(n, 0.5), obs, rew, term, trunc, cause)
        assert np.all(np.isfinite(obs)) and obs.dtype == np.float32 and np.all((rew > 0) & (rew <= 1))
        assert all(b.steps(i) == 1 for i in range(n))
        b.step(np.full((n, 1), 0.5, np.float32), obs, rew, term, trunc, cause)
        assert np.allclose(b.applied_all(), 6.0)  # 0.5 x 12 A, one period late
        assert b.states()[0, 0] == b.state(0)[0]
        assert not term.any() and not trunc.any() and not cause.any()


def test_rust_spec_terminates_truncates_and_names_the_cause():
    assert _core.cause_names() == [None, "angle", "soft_limit", "time_limit"]
    s = spec(max_angle_rad=0.5)
    assert s.terminated_by(0.0, 0.51) == "angle" and s.terminated_by(0.5, 0.0) == "soft_limit"
    assert s.terminated_by(0.49, -0.5) is None
    assert s.outcome(0.0, 0.0, 2000) == (False, True, "time_limit")
    assert s.outcome(0.6, 0.6, 2000) == (True, True, "angle")  # termination wins
    assert spec("swingup").terminated_by(0.0, 3.0) is None and spec("swingup").max_angle_rad == float("inf")
    # a start past the angle: the first step terminates, with its code
    b = batch(2, initial_low=[0, 0, 0.6, 0], initial_high=[0, 0, 0.6, 0], kicks=[])
    obs, rew, term, trunc, cause = buffers(2)
    b.step(np.zeros(2), obs, rew, term, trunc, cause)
    assert term.all() and list(cause) == [1, 1]
    # the command: clipped while saturating, scaled, NaN refused with the range
    assert s.command(2.0) == 12.0 and s.command(-0.25) == -3.0
    with pytest.raises(ValueError, match=r"action: must be finite, got NaN; allowed: finite numbers in \[-1, 1\]"):
        s.command(float("nan"))
    p = _core.Profile.builtin("report-rig")
    p.set_on("saturation", False)
    assert spec(profile=p).command(2.0) == 24.0  # ablation: applied as sent


def test_next_step_autoreset_in_rust_matches_a_lone_env():
    """Env i of a next-step batch steps, ends, is reset by the next step
    (reward 0, flags false) and continues its stream like a lone env."""
    n, w = 3, 4
    b = batch(n, autoreset="next_step", max_steps=4, kicks=[])
    lone = batch(1, max_steps=4, kicks=[])
    lone.reset_env(0, 2)  # env 2 of the batch is seeded 0 + 2
    obs, rew, term, trunc, cause = buffers(n, w)
    rows = []
    for k in range(9):
        b.step(np.full(n, 0.2), obs, rew, term, trunc, cause)
        rows.append(obs[2].copy())
        if k == 4:
            assert np.all(rew == 0) and not trunc.any() and all(b.steps(i) == 0 for i in range(n))
        if k in (3, 8):
            assert trunc.all() and list(cause) == [3, 3, 3]
    for k in range(9):
        if k == 4:
            lone.reset_env(0)
            o = lone.observation(0)
        else:
            o, *_ = lone.step_one(np.array([0.2]))
        assert np.array_equal(o, rows[k]), k


def test_same_step_autoreset_in_rust_keeps_the_final_row():
    n = 2
    b = batch(n, autoreset="same_step", max_steps=3, kicks=[])
    obs, rew, term, trunc, cause = buffers(n)
    final = np.full((n, 4), np.nan, np.float32)
    for _ in range(2):
        b.step(np.zeros(n), obs, rew, term, trunc, cause, final)
    assert np.isnan(final).all()
    b.step(np.zeros(n), obs, rew, term, trunc, cause, final)
    assert trunc.all() and np.isfinite(final).all() and all(b.steps(i) == 0 for i in range(n))
    assert np.array_equal(obs[0], b.observation(0)) and not np.array_equal(final, obs)


def test_track_row_ends_with_the_reference():
    b = batch(1, task="track")
    w = 2 * np.pi / 8.0
    assert b.obs_width == 6 and list(b.obs_bounds[-2:]) == [0.2, pytest.approx(0.2 * w)]
    for _ in range(300):
        o, *_ = b.step_one(np.zeros(1))
    t = b.time_s(0)
    assert t == pytest.approx(1.5)
    assert o[4] == np.float32(0.2 * np.sin(w * t)) and o[5] == np.float32(0.2 * w * np.cos(w * t))


def test_bad_buffers_and_indices_are_python_errors():
    b = batch(3)
    obs, rew, term, trunc, cause = buffers(3)
    with pytest.raises(ValueError, match=r"obs: shape must be \(3, 4\)"):
        b.step(np.zeros(3), np.zeros((3, 3), np.float32), rew, term, trunc, cause)
    with pytest.raises(ValueError, match="C-contiguous"):
        b.observe(np.zeros((4, 3), np.float32).T[:, :])
    with pytest.raises(TypeError):
        b.observe(np.zeros((3, 4), np.float64))  # wrong dtype
    with pytest.raises(ValueError, match=r"reward: shape must be \(3,\)"):
        b.step(np.zeros(3), obs, np.zeros(2), term, trunc, cause)
    with pytest.raises(ValueError, match=r"action\[1\]: must be a finite number, got NaN"):
        b.step(np.array([0.0, np.nan, 0.0]), obs, rew, term, trunc, cause)
    assert b.steps(0) == 0  # nothing stepped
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
    with pytest.raises(ValueError, match="autoreset: must be"):
        batch(1, autoreset="sometimes")


def test_bad_constructor_arguments():
    p = _core.Profile.builtin("report-rig")
    z = [0.0] * 4
    with pytest.raises(ValueError, match="num_envs: must be at least 1"):
        _core.Batch(spec(), 0, 0)
    with pytest.raises(ValueError, match="num_envs: must be at most 1000000"):
        _core.Batch(spec(), 10**12, 0)
    with pytest.raises(ValueError, match=r"initial_state.theta_rad: must be a finite range with low <= high"):
        spec(initial_low=[0, 0, 1, 0], initial_high=z)
    with pytest.raises(ValueError, match=r"kicks\[0\].time_s: must be >= 0 s"):
        spec(kicks=[(-1.0, 0.1)])
    with pytest.raises(ValueError, match=r"command_range: must be in \(0, 12\] A"):
        spec(command_range=-1.0)
    with pytest.raises(ValueError, match="observation: must be"):
        spec(observation="pixels")
    with pytest.raises(ValueError, match="task: must be"):
        spec("juggle")
    with pytest.raises(ValueError, match=r"max_angle_rad: must be in \(0, pi\]"):
        spec(max_angle_rad=float("nan"))
    with pytest.raises(ValueError, match=r"reference_amplitude_m: must be in \[0, 0.5\) m"):
        spec("track", reference_amplitude_m=0.6)
    with pytest.raises(ValueError, match="command_range: must be finite"):
        spec(command_range=float("inf"))
    assert p.get("rig.cart_mass_kg") > 0


def test_step_one_only_for_a_batch_of_one_and_trig_layout():
    with pytest.raises(ValueError, match="only for a batch of one"):
        batch(2).step_one(np.zeros(1))
    b = batch(1, task="swingup", observation="state")
    obs, reward, term, trunc, info = b.step_one(np.zeros(1))
    th = b.state(0)[2]
    assert obs.shape == (5,) and b.steps(0) == 1 and info == {} and 0 <= reward <= 1
    assert obs[2] == pytest.approx(np.cos(th), abs=1e-6) and obs[3] == pytest.approx(np.sin(th), abs=1e-6)


def test_actions_read_alike_from_contiguous_strided_float32_and_float64_arrays():
    """Contiguous action arrays are copied; a strided one goes through a
    readonly borrow: both paths, and both dtypes, step the envs alike."""
    n = 4
    a = np.array([0.375, -0.25, 0.125, 0.5])  # exact in float32 too
    strided = np.zeros((n, 3), np.float32)
    strided[:, 1] = a
    rows = []
    for action in (a, a.astype(np.float32), strided[:, 1], a.reshape(n, 1)):
        b = batch(n)
        obs, rew, term, trunc, cause = buffers(n)
        for _ in range(5):
            b.step(action, obs, rew, term, trunc, cause)
        rows.append((obs.copy(), [b.applied(i) for i in range(n)]))
    assert not strided[:, 1].flags["C_CONTIGUOUS"]
    for obs, applied in rows[1:]:
        assert np.array_equal(obs, rows[0][0]) and applied == rows[0][1]
    assert len(set(rows[0][1])) == n  # each env got its own action
    one = batch(1)
    o1, r1, *_ = one.step_one(np.zeros((1, 3), np.float32)[:, 1])
    assert o1.shape == (4,) and np.isfinite(r1)
