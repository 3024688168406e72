"""Registration, gymnasium's and SB3's env checkers, spaces, cards."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cartpend
from cartpend.envs import BalanceEnv, SwingUpEnv, TrackEnv

from conftest import ENV_IDS, make_vec


def test_registered_with_vector_entry_points():
    for env_id in ("cartpend/Balance-v0", "cartpend/Track-v0", "cartpend/SwingUp-v0"):
        spec = gym.spec(env_id)
        assert spec.entry_point.startswith("cartpend.envs:")
        assert spec.vector_entry_point.startswith("cartpend.vector:")


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasium_check_env_without_warnings(env_id, render_mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, render_mode=render_mode)
        check_env(env.unwrapped, skip_render_check=False)
        env.close()


@pytest.mark.parametrize("kwargs", [{"actuation": "voltage"}, {"action_units": "physical"}, {"observation": "state"}])
def test_check_env_variants(kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        if kwargs.get("action_units") == "physical":
            # A physical-units action space is by design not [-1, 1]; that is the only warning allowed.
            warnings.filterwarnings("ignore", message=".*symmetric and normalized space")
        check_env(gym.make("cartpend/Balance-v0", **kwargs).unwrapped)


def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(gym.make(env_id).unwrapped, warn=True)


def test_spaces_float32_and_scaling():
    env = gym.make("cartpend/Balance-v0")
    assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (4,)
    assert np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    phys = gym.make("cartpend/Balance-v0", action_units="physical")
    assert phys.action_space.high[0] == 12.0
    volt = gym.make("cartpend/Balance-v0", actuation="voltage", action_units="physical")
    assert volt.action_space.high[0] == 36.0
    assert gym.make("cartpend/Track-v0").observation_space.shape == (6,)
    assert gym.make("cartpend/SwingUp-v0").observation_space.shape == (5,)


def test_normalized_action_scales_to_amplifier_range():
    """Normalized 0.5 is 6 A; the command reaches the motor one period later (delay effect)."""
    env = gym.make("cartpend/Balance-v0", kicks=[]).unwrapped
    env.reset(seed=0)
    env.step(np.array([0.5], np.float32))
    env.step(np.array([0.5], np.float32))
    assert env.applied_command == pytest.approx(6.0)
    env.step(np.array([3.0], np.float32))  # clipped to 1
    env.step(np.array([3.0], np.float32))
    assert env.applied_command == pytest.approx(12.0)
    phys = gym.make("cartpend/Balance-v0", action_units="physical", kicks=[]).unwrapped
    phys.reset(seed=0)
    for _ in range(2):
        phys.step(np.array([6.0], np.float32))
    assert phys.applied_command == pytest.approx(6.0)


def test_command_range_narrows_the_box_and_nothing_else():
    """command_range=18 V: a full action commands 18 V, and action a gives exactly the run
    (readings, reward, termination) of the full-range env's action a x 18 / 36."""
    kw = dict(actuation="voltage", kicks=[], max_episode_steps=200)
    narrow = gym.make("cartpend/Balance-v0", command_range=18.0, **kw).unwrapped
    full = gym.make("cartpend/Balance-v0", **kw).unwrapped
    assert np.all(narrow.action_space.high == 1.0)
    assert gym.make("cartpend/Balance-v0", command_range=18.0, action_units="physical", **kw).action_space.high[0] == 18.0
    on, _ = narrow.reset(seed=3)
    of, _ = full.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(200):
        a = rng.uniform(-1.3, 1.3)  # beyond the box too: clipped to +-18 V, not +-36 V
        rn = narrow.step(np.array([a], np.float32))
        rf = full.step(np.array([np.clip(a, -1, 1) * 0.5], np.float32))
        np.testing.assert_array_equal(rn[0], rf[0])
        assert rn[1:4] == rf[1:4]
        if rn[2] or rn[3]:
            break
    assert abs(narrow.applied_command) <= 18.0 + 1e-12
    # a full action after the one-period delay: 18 V less the voltage dead zone the amplifier takes
    narrow.reset(seed=3)
    full.reset(seed=3)
    for _ in range(2):
        narrow.step(np.array([1.0], np.float32))
        full.step(np.array([0.5], np.float32))
    assert narrow.applied_command == full.applied_command != 0.0


def test_cards():
    for cls in (BalanceEnv, TrackEnv, SwingUpEnv):
        doc = cls.__doc__
        for section in ("Observation space", "Action space", "Reward", "Starting state", "Episode end",
                        "Arguments", "Version history"):
            assert f"## {section}" in doc, (cls.__name__, section)
        for word in ("rad", "m/s", "float32", "Termination", "Truncation", "actuation", "effects"):
            assert word in doc, (cls.__name__, word)


def test_rewards_bounded_and_termination(env_id):
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    env.reset(seed=3)
    ended = False
    for _ in range(3000):
        obs, r, term, trunc, _ = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        assert 0.0 <= r <= 1.0
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        if term or trunc:
            ended = True
            break
    assert ended


def test_balance_terminates_past_angle_and_truncates_on_time():
    env = gym.make("cartpend/Balance-v0", initial_state=([0, 0, 0.45, 2.0], [0, 0, 0.45, 2.0]), kicks=[])
    env.reset(seed=0)
    term = False
    for _ in range(200):
        _, _, term, trunc, _ = env.step(np.zeros(1, np.float32))
        if term:
            break
    assert term and abs(env.unwrapped.state[2]) > 0.5
    env = gym.make("cartpend/Balance-v0", max_episode_steps=7, kicks=[], initial_state="report")
    env.reset(seed=0)
    flags = [env.step(np.zeros(1, np.float32))[3] for _ in range(7)]
    assert flags == [False] * 6 + [True]
    env = gym.make("cartpend/Balance-v0", episode_length_s=0.1)
    assert env.unwrapped.task.spec.max_steps == 20


def test_soft_limit_terminates():
    env = gym.make("cartpend/SwingUp-v0")
    env.reset(seed=0)
    for _ in range(2000):
        _, _, term, trunc, _ = env.step(np.ones(1, np.float32))
        if term or trunc:
            break
    assert term and abs(env.unwrapped.state[0]) >= 0.5


def _card_reward(env_id, x, th, w, u, t):
    """Each card's reward formula, written out here apart from the Rust spec."""
    soft, u_max = 0.5, 12.0
    if "Track" in env_id:
        err = x - 0.2 * np.sin(2 * np.pi * t / 8.0)
        c = np.minimum((err / 0.05) ** 2, 1) + 0.5 * np.minimum((err / 0.25) ** 2, 1)
    else:
        c = np.minimum((x / soft) ** 2, 1)
    spin = 1 - 0.5 * np.minimum((w / 5.0) ** 2, 1) if "SwingUp" in env_id else 1.0
    return 0.5 * (1 + np.cos(th)) * (1 - 0.5 * c) * (1 - 0.1 * np.minimum((u / u_max) ** 2, 1)) * spin


def test_the_spec_reward_is_the_cards_formula_and_is_what_step_returns():
    """The Rust spec's reward is the formula on each card; a step returns it
    for the true state, the applied command and the time after the step."""
    for env_id in ENV_IDS:
        env = gym.make(env_id).unwrapped
        spec = env.task.spec
        rng = np.random.default_rng(1)
        x, th, u, t = rng.uniform(-0.6, 0.6, 50), rng.uniform(-4, 4, 50), rng.uniform(-15, 15, 50), rng.uniform(0, 20, 50)
        w = rng.uniform(-8, 8, 50)
        got = [spec.reward(*args) for args in zip(x, th, w, u, t)]
        np.testing.assert_allclose(got, _card_reward(env_id, x, th, w, u, t), rtol=1e-12, atol=1e-15)
        env.reset(seed=3)
        for k in range(40):
            _, r, *_ = env.step(np.array([0.3 * np.sin(k / 5)], np.float32))
            s = env.state
            assert r == pytest.approx(_card_reward(env_id, s[0], s[2], s[3], env.applied_command, env.time_s), rel=1e-12)
            assert r == spec.reward(s[0], s[2], s[3], env.applied_command, env.time_s)


def test_effect_switches_and_state_observation():
    a = gym.make("cartpend/Balance-v0", kicks=[], initial_state="report")
    b = gym.make("cartpend/Balance-v0", kicks=[], initial_state="report",
                 effects={"sensor_noise": False, "angle_offset": False, "encoder_quantization": False,
                          "adc_quantization": False})
    s = gym.make("cartpend/Balance-v0", kicks=[], initial_state="report", observation="state")
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    os_, _ = s.reset(seed=5)
    assert os_[2] == np.float32(0.2)
    assert ob[2] == np.float32(0.2)          # perfect sensors read the true angle
    assert oa[2] != ob[2]                    # the default profile's sensors do not
    assert not b.unwrapped.profile.is_on("sensor_noise")
    assert a.unwrapped.profile.is_on("sensor_noise")


def test_profiles_by_name_path_dict(tmp_path):
    p = cartpend.Profile.builtin("report-identified")
    path = tmp_path / "rig.toml"
    path.write_text(p.to_toml())
    for profile in ("report-identified", str(path), path, p):
        env = gym.make("cartpend/Balance-v0", profile=profile)
        assert env.unwrapped.profile == p
    env = gym.make("cartpend/Balance-v0", profile={"actuation": "voltage", "effects": {"saturation": {"on": True}}})
    prof = env.unwrapped.profile
    assert prof.actuation == "voltage" and prof.effects_on() == ["saturation"]
    assert env.action_space.high[0] == 1.0
    env = gym.make("cartpend/Balance-v0", profile={"base": "report-rig", "rig": {"cart_mass_kg": 1.4},
                                                   "effects": {"coulomb": {"coulomb_n": 4.0}, "stribeck": {"on": True}},
                                                   "randomize": {"rig.pendulum_mass_kg": (0.25, 0.3)}})
    prof = env.unwrapped.profile
    base = cartpend.Profile.builtin("report-rig")
    assert prof.get("rig.cart_mass_kg") == 1.4 and prof.get("effects.coulomb.coulomb_n") == 4.0
    assert prof.effects_on() == sorted(base.effects_on() + ["stribeck"], key=cartpend.effect_names().index)
    assert prof.randomize() == [("rig.pendulum_mass_kg", 0.25, 0.3)]
    with pytest.raises(ValueError, match="profile.colour: unknown key; allowed: base, actuation"):
        gym.make("cartpend/Balance-v0", profile={"base": "report-rig", "colour": 1})
    env = gym.make("cartpend/Balance-v0", params={"rig.cart_mass_kg": 2.0})
    assert env.unwrapped.profile.get("rig.cart_mass_kg") == 2.0


def test_randomize_draws_per_reset():
    env = gym.make("cartpend/Balance-v0", randomize={"rig.cart_mass_kg": (1.0, 2.0)}, kicks=[],
                   initial_state="report", observation="state")
    assert env.unwrapped.profile.randomize() == [("rig.cart_mass_kg", 1.0, 2.0)]
    finals = set()
    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(50):
            obs, *_ = env.step(np.full(1, 0.3, np.float32))
        finals.add(float(obs[0]))
    assert len(finals) == 3


FRICTION_PATHS = ["effects.viscous.rail_viscous_n_s_per_m", "effects.coulomb.coulomb_n", "effects.stiction.breakaway_n"]


def _cart_after(env, seed, steps=60):
    env.reset(seed=seed)
    for _ in range(steps):
        obs, *_ = env.step(np.full(1, 0.5, np.float32))
    return float(obs[0])


def test_a_scale_group_draws_one_factor_per_reset():
    kw = dict(kicks=[], initial_state="report", observation="state")
    group = {"scale": {"rail_friction": {"factor": (0.7, 1.6), "paths": FRICTION_PATHS}}}
    env = gym.make("cartpend/Balance-v0", randomize=group, **kw)
    assert env.unwrapped.profile.randomize_scales() == [("rail_friction", 0.7, 1.6, FRICTION_PATHS)]
    assert len({_cart_after(env, seed) for seed in range(3)}) == 3
    # A factor pinned to 1 draws the profile's own values: the run is the plain one.
    pinned = gym.make("cartpend/Balance-v0", randomize={"scale": {"rail_friction": {"factor": (1.0, 1.0), "paths": FRICTION_PATHS}}}, **kw)
    plain = gym.make("cartpend/Balance-v0", **kw)
    assert _cart_after(pinned, 5) == _cart_after(plain, 5)


def test_the_default_randomization_scales_the_rail_friction_together():
    from cartpend.benchmark import variant_profile
    from cartpend.recipes import randomize_ranges

    group = randomize_ranges()["scale"]["rail_friction"]
    assert group["paths"] == FRICTION_PATHS
    base = cartpend.Profile.builtin("report-rig")
    factors = []
    for k in range(5):
        drawn = variant_profile(f"random-{k}", None)
        assert not drawn.randomize() and not drawn.randomize_scales(), "a held-out rig is one fixed rig"
        f = [drawn.get(p) / base.get(p) for p in FRICTION_PATHS]
        assert max(f) - min(f) < 1e-12, f"random-{k}: friction levels drawn apart: {f}"
        assert group["factor"][0] <= f[0] <= group["factor"][1]
        factors.append(f[0])
    assert len(set(factors)) == 5


def test_a_profile_draw_is_the_rig_an_env_of_that_seed_simulates():
    """`Profile.draw(seed)` is env-core's draw, from the stream an env seeded
    `seed` resets with: the amplifier limit it draws is the one that env's
    first episode runs on, and another seed draws another."""
    ranges = {"effects.saturation.max_current_a": (8.0, 12.0), "rig.cart_mass_kg": (1.2, 1.4)}
    env = gym.make("cartpend/Balance-v0", randomize=ranges)
    for seed in (0, 5):
        env.reset(seed=seed)
        drawn = env.unwrapped.profile.draw(seed)
        assert drawn.get("effects.saturation.max_current_a") == env.unwrapped._batch.amp_limit(0)
    assert env.unwrapped.profile.draw(0) != env.unwrapped.profile.draw(5)
    base = cartpend.Profile.builtin("report-rig")
    assert base.draw(3) == base, "nothing randomized: the draw is the profile"


def test_kicks_change_the_trajectory():
    a = gym.make("cartpend/Balance-v0", kicks=[], initial_state="report", observation="state")
    b = gym.make("cartpend/Balance-v0", kicks=[(0.05, 1.0)], initial_state="report", observation="state")
    a.reset(seed=0)
    b.reset(seed=0)
    for k in range(20):
        oa = a.step(np.zeros(1, np.float32))[0]
        ob = b.step(np.zeros(1, np.float32))[0]
        if k < 10:
            assert np.array_equal(oa, ob)
    assert ob[3] - oa[3] == pytest.approx(1.0, abs=0.2)


def test_seeding_is_deterministic(env_id):
    e1, e2 = gym.make(env_id), gym.make(env_id)
    o1, _ = e1.reset(seed=42)
    o2, _ = e2.reset(seed=42)
    assert np.array_equal(o1, o2)
    o3, _ = e1.reset(seed=43)
    assert not np.array_equal(o1, o3)


def test_the_fast_step_is_the_class_step(env_id):
    """Without a window the instance's `step` is the Rust call (one frame
    less); it must give exactly what the class's `step` gives."""
    fast, slow = gym.make(env_id).unwrapped, gym.make(env_id).unwrapped
    assert fast.step is not type(fast).step and "step" in vars(fast)
    fast.reset(seed=5)
    slow.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(300):
        a = rng.uniform(-1, 1, 1).astype(np.float32)
        f, s = fast.step(a), type(slow).step(slow, a)
        assert np.array_equal(f[0], s[0]) and f[1:] == s[1:]
        if f[2] or f[3]:
            fast.reset()
            slow.reset()


def test_a_subclass_step_is_not_shadowed_by_the_fast_step():
    class Logged(BalanceEnv):
        def step(self, action):
            return super().step(action)

    env = Logged()
    assert "step" not in vars(env), "the subclass's step was shadowed"
    env.reset(seed=0)
    assert env.step(np.zeros(1, np.float32))[0].shape == env.observation_space.shape


def test_unseeded_envs_differ():
    o1, _ = gym.make("cartpend/Balance-v0").reset()
    o2, _ = gym.make("cartpend/Balance-v0").reset()
    assert not np.array_equal(o1, o2)


def test_vector_env_checks():
    v = make_vec("cartpend/Balance-v0", 4)
    assert isinstance(v, gym.vector.VectorEnv)
    assert v.metadata["autoreset_mode"] is gym.vector.AutoresetMode.NEXT_STEP
    assert v.observation_space.shape == (4, 4) and v.action_space.shape == (4, 1)
    obs, _ = v.reset(seed=0)
    assert obs.dtype == np.float32 and v.observation_space.contains(obs)
    s = make_vec("cartpend/Balance-v0", 4, autoreset_mode="same_step")
    assert s.metadata["autoreset_mode"] is gym.vector.AutoresetMode.SAME_STEP


def test_saturation_off_is_an_ablation_a_command_beyond_the_box_is_applied():
    """Issue 11: the env clipped 14 A to the 12 A box with saturation on or
    off, while the Rust Batch applies 14 A without saturation."""
    applied = {}
    for on in (True, False):
        env = gym.make("cartpend/Balance-v0", action_units="physical", effects={"saturation": on}, kicks=[])
        env.reset(seed=0)
        for _ in range(3):  # through the command delay
            env.step(np.array([14.0], np.float32))
        applied[on] = env.unwrapped.applied_command
    assert applied[True] == 12.0
    assert applied[False] == pytest.approx(14.0)
