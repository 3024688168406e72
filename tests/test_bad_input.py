"""Every bad input is a ValueError or TypeError that says what is wrong and what is allowed."""

import gymnasium as gym
import numpy as np
import pytest

import cartpend
import cartpend.envs
from conftest import make_vec


@pytest.fixture
def env():
    e = gym.make("cartpend/Balance-v0")
    e.reset(seed=0)
    return e


@pytest.fixture
def venv():
    v = make_vec("cartpend/Balance-v0", 4)
    v.reset(seed=0)
    return v


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action(env, venv, bad):
    with pytest.raises(ValueError, match=r"action: must be a finite number, got .*allowed: finite numbers in \[-1, 1\]"):
        env.step(np.array([bad], np.float32))
    a = np.zeros((4, 1), np.float32)
    a[2] = bad
    with pytest.raises(ValueError, match=r"action\[2\]: must be a finite number"):
        venv.step(a)
    # nothing was stepped: the state is unchanged and the envs still work
    assert np.all(np.isfinite(venv.step(np.zeros((4, 1), np.float32))[0]))
    assert np.all(np.isfinite(env.step(np.zeros(1, np.float32))[0]))


@pytest.mark.parametrize("shape", [(2,), (1, 2), (3, 1, 1)])
def test_wrong_shape_single(env, shape):
    with pytest.raises(ValueError, match=r"action: shape .* is not allowed; expected \(1,\)"):
        env.step(np.zeros(shape, np.float32))


@pytest.mark.parametrize("shape", [(3, 1), (4, 2), (5,), (1,)])
def test_wrong_shape_vector(venv, shape):
    with pytest.raises(ValueError, match=r"expected \(4, 1\) or \(4,\)"):
        venv.step(np.zeros(shape, np.float32))


@pytest.mark.parametrize("action", [np.array(["a"]), np.array([1 + 2j]), np.array([None], dtype=object),
                                    np.array([True]), "1.0", [object()], True])
def test_wrong_dtype(env, action):
    with pytest.raises(TypeError, match="action: .*(not allowed|does not convert)"):
        env.step(action)


def test_accepted_action_forms(env):
    for a in (np.zeros(1, np.float64), np.zeros(1, np.int32), [0.0], 0.0, 0, np.float32(0.0)):
        obs, *_ = env.step(a)
        assert obs.dtype == np.float32


def test_unknown_kwarg():
    with pytest.raises(TypeError, match=r"unknown keyword argument\(s\) 'colour'.*allowed: .*actuation"):
        gym.make("cartpend/Balance-v0", colour="red")
    with pytest.raises(TypeError, match="'reference_period_s'"):
        gym.make("cartpend/Balance-v0", reference_period_s=3.0)  # a Track keyword
    with pytest.raises(TypeError, match="'max_angle_rad'"):
        gym.make("cartpend/SwingUp-v0", max_angle_rad=1.0)
    with pytest.raises(TypeError, match="'colour'"):
        make_vec("cartpend/Balance-v0", 2, colour="red")


@pytest.mark.parametrize(
    "kwargs, error, message",
    [
        ({"profile": "no-such-profile"}, ValueError, 'profile: "no-such-profile" is not a built-in profile .*report-rig.* nor a path'),
        ({"profile": 3}, TypeError, "profile: must be"),
        ({"profile": {"rig": {"cart_mass_kg": -1.0}}}, ValueError, r"rig.cart_mass_kg: must be in \[0.001, 100\] kg, got -1"),
        ({"profile": {"rig": {"cart_mass": 1.0}}}, ValueError, "rig.cart_mass: unknown parameter; allowed: cart_mass_kg"),
        ({"profile": {"colour": "red"}}, ValueError, "colour: unknown key; allowed: name"),
        ({"profile": {"effects": {"coulomb": {"on": 1}}}}, ValueError, "effects.coulomb.on: must be true or false"),
        ({"profile": {"rig": {"cart_mass_kg": object()}}}, TypeError, "rig.cart_mass_kg: must be a dict, list"),
        ({"effects": {"friction": False}}, ValueError, 'effects: unknown effect "friction"; allowed: viscous, coulomb'),
        ({"effects": {"coulomb": "no"}}, TypeError, r"effects.coulomb: must be True or False, got 'no'"),
        ({"effects": ["coulomb"]}, TypeError, "effects: must be a dict"),
        ({"params": {"rig.cart_mass_kg": 1e6}}, ValueError, r"rig.cart_mass_kg: must be in \[0.001, 100\] kg"),
        ({"params": {"effects.stiction.breakaway_n": 1.0}}, ValueError, "breakaway_n: must be >= effects.coulomb.coulomb_n"),
        ({"randomize": {"rig.cart_mass_kg": (2.0, 1.0)}}, ValueError, "low 2 must not exceed high 1"),
        ({"randomize": {"rig.cart_mass_kg": 2.0}}, TypeError, r"must be a \(low, high\) pair"),
        ({"randomize": {"scale": {"f": {"factor": (float("nan"), 1.5), "paths": ["effects.coulomb.coulomb_n"]}}}},
         ValueError, r"randomize.scale.f.factor: must be in \(0, 10\], got NaN"),
        ({"randomize": {"scale": {"f": {"factor": (0.7, float("inf")), "paths": ["effects.coulomb.coulomb_n"]}}}},
         ValueError, r"randomize.scale.f.factor: must be in \(0, 10\], got inf"),
        ({"randomize": {"scale": {"f": {"factor": (0.0, 1.5), "paths": ["effects.coulomb.coulomb_n"]}}}},
         ValueError, r"randomize.scale.f.factor: must be in \(0, 10\]"),
        ({"randomize": {"scale": {"f": {"factor": 1.5, "paths": ["effects.coulomb.coulomb_n"]}}}},
         TypeError, r"randomize.scale.f.factor: must be a \(low, high\) pair"),
        ({"randomize": {"scale": {"f": {"factor": (0.7, 1.5), "paths": "effects.coulomb.coulomb_n"}}}},
         TypeError, r"randomize.scale.f.paths: must be a list of dotted parameter paths"),
        ({"randomize": {"scale": {"f": {"factor": (0.7, 1.5), "paths": [], "gain": 2}}}},
         ValueError, r"randomize.scale.f.gain: unknown key; allowed: factor, paths"),
        ({"randomize": {"effects.coulomb.coulomb_n": (4.0, 5.0),
                        "scale": {"f": {"factor": (0.7, 1.5), "paths": ["effects.coulomb.coulomb_n"]}}}},
         ValueError, "own \\[randomize\\] range"),
        ({"randomize": {"scale": {"f": {"factor": (0.7, 1.5), "paths": ["effects.delay.command_delay_samples"]}}}},
         ValueError, "whole count"),
        ({"observer_profile": "no-such-profile"}, ValueError, 'observer_profile: "no-such-profile" is not a built-in profile'),
        ({"observer_profile": 3}, TypeError, "observer_profile: must be a built-in name"),
        ({"actuation": "force"}, ValueError, 'actuation: must be one of "current", "voltage", got "force"'),
        ({"observation": "pixels"}, ValueError, 'observation: must be "measured", "state", "history" or "estimate", got "pixels"'),
        ({"action_units": "amps"}, ValueError, 'action_units: must be "normalized" or "physical"'),
        ({"command_range": float("nan")}, ValueError, "command_range: must be finite, got NaN"),
        ({"command_range": float("inf")}, ValueError, "command_range: must be finite, got inf"),
        ({"command_range": 0.0}, ValueError, r"command_range: must be in \(0, 12\] A \(the amplifier range\), got 0$"),
        ({"command_range": 13.0}, ValueError, r"command_range: must be in \(0, 12\] A"),
        ({"command_range": 40.0, "actuation": "voltage"}, ValueError, r"command_range: must be in \(0, 36\] V"),
        ({"command_range": "18"}, TypeError, "command_range: must be a number, got str"),
        ({"render_mode": "ascii"}, ValueError, "render_mode: must be None"),
        ({"episode_length_s": -1.0}, ValueError, r"episode_length_s: must be in \(0, 604800\] s"),
        ({"episode_length_s": float("nan")}, ValueError, "episode_length_s: must be finite"),
        ({"kicks": [(1.0,)]}, TypeError, r"kicks\[0\]: must be a \(time_s, delta_theta_dot_rad_s\) pair"),
        ({"kicks": [(-1.0, 1.0)]}, ValueError, r"kicks\[0\].time_s: must be >= 0 s"),
        ({"kicks": [(1.0, float("inf"))]}, ValueError, r"kicks\[0\].delta_theta_dot_rad_s: must be a finite number in \[-50, 50\]"),
        ({"initial_state": ([0, 0, 0.3, 0], [0, 0, 0.1, 0])}, ValueError, r"initial_state.theta_rad: must be a finite range with low <= high, got \[0.3, 0.1\]"),
        ({"initial_state": "upright"}, ValueError, 'initial_state: must be "report"'),
        ({"max_angle_rad": 7.0}, ValueError, r"max_angle_rad: must be in \(0, pi\]"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode=.ascii.")
def test_bad_configuration(kwargs, error, message):
    with pytest.raises(error, match=message):
        gym.make("cartpend/Balance-v0", **kwargs)


def test_bad_episode_steps():
    # gymnasium.make consumes max_episode_steps itself (TimeLimit); the vector env and the class take it.
    with pytest.raises(ValueError, match=r"max_episode_steps: must be in \[1, 1000000000\], got 0"):
        make_vec("cartpend/Balance-v0", 2, max_episode_steps=0)
    with pytest.raises(TypeError, match="max_episode_steps: must be an int"):
        cartpend.envs.BalanceEnv(max_episode_steps=2.5)


def test_bad_profile_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[rig]\ncart_mass_kg = 'heavy'\n")
    with pytest.raises(ValueError, match="rig.cart_mass_kg: must be a number"):
        gym.make("cartpend/Balance-v0", profile=bad)
    bad.write_text("not = [valid")
    with pytest.raises(ValueError, match="profile: not valid TOML"):
        gym.make("cartpend/Balance-v0", profile=str(bad))


def test_track_and_vector_specific():
    with pytest.raises(ValueError, match="reference_amplitude_m: must be in"):
        gym.make("cartpend/Track-v0", reference_amplitude_m=0.9)
    with pytest.raises(ValueError, match=r"num_envs: must be in \[1, "):
        make_vec("cartpend/Balance-v0", 0)
    with pytest.raises(ValueError, match="autoreset_mode: must be"):
        make_vec("cartpend/Balance-v0", 2, autoreset_mode="whenever")


def test_bad_seeds(env, venv):
    with pytest.raises(ValueError, match=r"seed: must be an int in \[0, 2\*\*64\)"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match=r"seed\[1\]: must be an int in \[0, 2\*\*64\) or None"):
        venv.reset(seed=[1, "x", 2, 3])


def test_profile_api_errors():
    p = cartpend.Profile.builtin("report-rig")
    with pytest.raises(ValueError, match="unknown built-in profile"):
        cartpend.Profile.builtin("nope")
    with pytest.raises(ValueError, match="effects.coulomb.coulomb_n: must be in"):
        p.set("effects.coulomb.coulomb_n", -3.0)
    with pytest.raises(ValueError, match="must be rig.KEY or effects.EFFECT.KEY"):
        p.get("cart_mass_kg")
    with pytest.raises(ValueError, match="unknown effect"):
        p.set_on("nope", True)


def test_no_nan_observation_under_extreme_actions():
    v = make_vec("cartpend/SwingUp-v0", 16, actuation="voltage", effects={"soft_limit": False},
                 autoreset_mode="same_step")
    v.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(1000):
        obs, rew, *_ = v.step(np.sign(rng.standard_normal((16, 1))).astype(np.float32) * 5)
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew))
        assert v.observation_space.contains(obs)


UNSTABLE = dict(
    params={"rig.control_period_s": 0.5, "rig.substeps": 1, "rig.cart_mass_kg": 0.001, "rig.pendulum_mass_kg": 100,
            "effects.saturation.max_current_a": 1000},
    effects={"soft_limit": False},
)


def test_diverged_simulation_is_an_error_not_a_nan():
    env = gym.make("cartpend/SwingUp-v0", **UNSTABLE)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="env 0: the simulation diverged .*rig.substeps"):
        for k in range(200):
            obs, r, *_ = env.step(np.array([1.0 if k % 2 else -1.0], np.float32))
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
    # no soft-limit termination either, so that the vector env runs on until it diverges
    kw = dict(UNSTABLE, params={**UNSTABLE["params"], "effects.soft_limit.soft_limit_m": 100.0})
    v = make_vec("cartpend/SwingUp-v0", 3, **kw)
    v.reset(seed=0)
    with pytest.raises(ValueError, match=r"env \d: the simulation diverged"):
        for k in range(200):
            obs, r, *_ = v.step(np.full((3, 1), 1.0 if k % 2 else -1.0, np.float32))
            assert np.all(np.isfinite(obs))
    # Issue 11: the batch wrote the NaNs into the caller's buffers before it raised.
    inner = v.unwrapped if hasattr(v, "unwrapped") else v
    assert np.all(np.isfinite(inner._obs)) and np.all(np.isfinite(inner._rewards))


def test_bad_initial_state_forms():
    with pytest.raises(TypeError, match=r"initial_state: must be \"report\" or \(low, high\)"):
        gym.make("cartpend/Balance-v0", initial_state=3)
    with pytest.raises(TypeError, match=r"initial_state.low\[1\]: must be a number, got str"):
        gym.make("cartpend/Balance-v0", initial_state=([0, "a", 0, 0], [0, 0, 0, 0]))
    with pytest.raises(ValueError, match="each have 4 entries"):
        gym.make("cartpend/Balance-v0", initial_state=([0, 0, 0], [0, 0, 0]))


# -- issue 13, "Messages": each names its field
def test_seeds_beyond_64_bits_name_the_field():
    import gymnasium as gym

    env = gym.make("cartpend/Balance-v0")
    with pytest.raises(ValueError, match=r"seed: must be an int in \[0, 2\*\*64\)"):
        env.reset(seed=2**64)
    venv = gym.make_vec("cartpend/Balance-v0", num_envs=3, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match=r"seed: must be an int in \[0, 2\*\*64 - num_envs\]"):
        venv.reset(seed=2**64 - 2)
    with pytest.raises(TypeError, match="seed: must be an int, a list of ints"):
        venv.reset(seed=1.0)
    with pytest.raises(ValueError, match=r"env_index: must be an int in \[0, 3\)"):
        venv.unwrapped.kick(-1, 0.1)


def test_an_absurd_num_envs_is_refused_not_allocated():
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"num_envs: must be in \[1, 1000000\]"):
        gym.make_vec("cartpend/Balance-v0", num_envs=10**12, vectorization_mode="vector_entry_point")


def test_profile_check_names_the_file_that_failed(tmp_path, capsys):
    from cartpend.cli import main as cli_main

    bad = tmp_path / "b.toml"
    bad.write_text('name = "b"\nactuation = "current"\n[rig]\ncart_mass_kg = -1\n')
    assert cli_main(["profile", "check", "report-rig", str(bad)]) == 2
    assert str(bad) in capsys.readouterr().err


@pytest.mark.parametrize("edit, message", [
    (("soft_limit_m = 0.5", "soft_limit_m = 50.0"), "effects.soft_limit.soft_limit_m: must be a finite number in (0, 0.77]"),
    (("soft_limit_m = 0.5", "soft_limit_m = 0.0"), "effects.soft_limit.soft_limit_m: must be a finite number in (0, 0.77]"),
    (None, "must have saturation on"),  # an empty file: every effect off
])
def test_profile_check_refuses_what_deploy_refuses(tmp_path, capsys, edit, message):
    """Issue 34: `profile check` said "ok" to a soft limit of 50 m or 0 and to an empty file, which
    `cartpend deploy` then refused; both now call the rig crate's one check."""
    import cartpend
    from cartpend.cli import main as cli_main

    path = tmp_path / "p.toml"
    text = cartpend.Profile.builtin("report-rig").to_toml()
    if edit is not None:
        assert edit[0] in text
        text = text.replace(edit[0], edit[1])
    path.write_text(text if edit is not None else "")
    assert cli_main(["profile", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "a rig deployment refuses it" in err and message in err, err
    import subprocess

    from cartpend.cli._forward import find_tool

    deploy = subprocess.run([find_tool("cartpend-rig"), "deploy", "--rig", "sim://", "--profile", str(path), "--seconds", "0.1",
                             "--status-every", "0", "--log", str(tmp_path / "r.log")], capture_output=True, text=True, timeout=120)
    assert deploy.returncode != 0 and message in deploy.stderr, deploy.stderr
    assert cli_main(["profile", "check", "report-rig", "report-identified"]) == 0


def test_an_option_before_the_command_is_named(capsys):
    from cartpend.cli import main as cli_main

    with pytest.raises(SystemExit):
        cli_main(["--bogus"])
    assert "unrecognized option '--bogus'" in capsys.readouterr().err


def test_profile_changes_are_validated_together_in_any_order():
    """Issue 11: Coulomb friction raised above the old breakaway failed when
    set first, and worked in the reverse order."""
    both = [("effects.coulomb.coulomb_n", 7.0), ("effects.stiction.breakaway_n", 8.0)]
    for order in (both, both[::-1]):
        env = gym.make("cartpend/Balance-v0", params=dict(order))
        assert env.unwrapped.profile.get("effects.coulomb.coulomb_n") == 7.0
        p = cartpend._core.Profile.builtin("report-rig")
        for path, v in order:
            p.set(path, v)
        p.validate()
    with pytest.raises(ValueError, match=r"effects\.stiction\.breakaway_n: must be >= effects\.coulomb\.coulomb_n \(7 N\)"):
        gym.make("cartpend/Balance-v0", params={"effects.coulomb.coulomb_n": 7.0})
    with pytest.raises(ValueError, match="breakaway_n: must be >="):
        gym.make("cartpend/Balance-v0", profile={"base": "report-rig", "effects": {"coulomb": {"coulomb_n": 7.0}}})



# -- issue 34, the lows: bounds where there were none, and messages that name the field
def test_initial_state_and_kicks_are_bounded():
    """x = 100 m and x_dot = 50 m/s were accepted as a start, and `kick(1e308)` too (the divergence
    that followed blamed the profile)."""
    for low, high, match in [([0, 0, 0, 0], [100, 0, 0, 0], r"initial_state high\[0\] \(x_m\): must be in \(-0.5, 0.5\) m"),
                             ([0, -50, 0, 0], [0, 0, 0, 0], r"initial_state low\[1\] \(x_dot_m_s\): must be in \[-10, 10\]"),
                             ([0, 0, 0, 0], [0, 0, 7, 0], r"initial_state high\[2\] \(theta_rad\): must be in \[-6.28319, 6.28319\]"),
                             ([0, 0, 0, -1e9], [0, 0, 0, 0], r"initial_state low\[3\] \(theta_dot_rad_s\): must be in \[-50, 50\]")]:
        with pytest.raises(ValueError, match=match):
            gym.make("cartpend/Balance-v0", initial_state=(low, high))
    gym.make("cartpend/SwingUp-v0", initial_state=([0.4, -1, np.pi, -1], [0.4, 1, np.pi, 1])).close()
    env = gym.make("cartpend/Balance-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"delta_theta_dot_rad_s: must be in \[-50, 50\] rad/s, got 1e308"):
        env.unwrapped.kick(1e308)
    venv = make_vec("cartpend/Balance-v0", 2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"delta_theta_dot_rad_s: must be in \[-50, 50\]"):
        venv.unwrapped.kick(1, -51.0)
    env.unwrapped.kick(50.0)  # the bound itself is a kick
    with pytest.raises(ValueError, match=r"kicks\[0\].delta_theta_dot_rad_s: must be a finite number in \[-50, 50\]"):
        gym.make("cartpend/Balance-v0", kicks=[(1.0, 1e308)]).reset(seed=0)


def test_episode_length_is_bounded_with_its_name_not_an_overflow_error():
    with pytest.raises(ValueError, match=r"episode_length_s: must be in \(0, 604800\] s"):
        gym.make("cartpend/Balance-v0", episode_length_s=1e300)
    with pytest.raises(ValueError, match=r"max_episode_steps: must be in \[1, 1000000000\]"):
        cartpend.envs.BalanceEnv(max_episode_steps=2**70)


@pytest.mark.parametrize("make", [lambda: gym.make("cartpend/Balance-v0"), lambda: make_vec("cartpend/Balance-v0", 2),
                                  lambda: cartpend.RigEnv("sim://", verbose=False)])
def test_envs_refuse_pickling_and_copying_with_a_clear_error(make, tmp_path, monkeypatch):
    import copy
    import pickle

    monkeypatch.chdir(tmp_path)
    env = make()
    try:
        for f in (pickle.dumps, copy.deepcopy, copy.copy):
            with pytest.raises(TypeError, match="cartpend environments cannot be pickled or copied .*make a new one"):
                f(env.unwrapped if f is copy.copy else env)
    finally:
        env.close()


def test_stepping_one_vector_env_from_two_threads_is_refused_by_name():
    """It raised pyo3's bare "RuntimeError: Already borrowed" (the batch is borrowed by the other
    thread's step, which runs in Rust without the GIL). The batch here answers as pyo3 does then,
    deterministically; any other RuntimeError passes unchanged."""
    venv = make_vec("cartpend/Balance-v0", 2)
    venv.reset(seed=0)
    inner = venv.unwrapped

    class Borrowed:
        def __init__(self, message):
            self.message = message

        def step(self, *args):
            raise RuntimeError(self.message)

    real = inner._batch
    try:
        inner._batch = Borrowed("Already borrowed")
        with pytest.raises(RuntimeError, match="called from two threads at once; .*make one per thread"):
            venv.step(np.zeros((2, 1), np.float32))
        inner._batch = Borrowed("something else")
        with pytest.raises(RuntimeError, match="^something else$"):
            venv.step(np.zeros((2, 1), np.float32))
    finally:
        inner._batch = real
