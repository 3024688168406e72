"""Issue 5: `cartpend.RigEnv`, the gymnasium env over a rig, against the simulated rig (`sim://`).

The rig, the link and the loop's clock are simulated (issue 13): the loop
waits for each `step` in real time and runs in virtual time, so nothing here
depends on how busy the machine is. The real transports have their own
smoke tests (rig/tests/realtime_smoke.rs, tests/test_rig_realtime.py)."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import threading

import gymnasium as gym
import numpy as np
import pytest

import cartpend
from cartpend import _core
from cartpend.policies import RustPolicy
from cartpend.cli import main as cli_main
from cartpend.cli._forward import find_tool

# Nothing listens here: constructing a RigEnv opens the socket but sends nothing.
NOWHERE = "udp://127.0.0.1:9"

# The default timeouts: in virtual time no stall of this machine reaches the loop.
TOLERANT = dict(verbose=False)


@pytest.fixture
def virtual_rig():
    """A simulated rig near upright, with the assistant who lifts a fallen pendulum."""
    return "sim://?initial=0,0,0.05,0&assist=0.5"


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("cartpend/Balance-v0", {}),
        ("cartpend/Balance-v0", {"actuation": "voltage", "action_units": "physical"}),
        ("cartpend/Track-v0", {"reference_amplitude_m": 0.1}),
        ("cartpend/SwingUp-v0", {}),
    ],
)
def test_spaces_are_the_simulated_envs(env_id, kwargs, tmp_path):
    sim = gym.make(env_id, **kwargs)
    rig = cartpend.RigEnv(NOWHERE, env_id, log_dir=str(tmp_path), **kwargs)
    assert rig.observation_space == sim.observation_space
    assert rig.action_space == sim.action_space
    rig.close()
    sim.close()


def test_registered_with_gymnasium_and_renders(tmp_path):
    env = gym.make(cartpend.RIG_ENV_ID, rig=NOWHERE, task="track", log_dir=str(tmp_path), render_mode="rgb_array")
    assert isinstance(env.unwrapped, cartpend.RigEnv)
    assert env.observation_space == gym.make("cartpend/Track-v0").observation_space
    frame = env.unwrapped.render()  # before reset: the cart at the centre
    assert frame.shape == (480, 600, 3) and frame.dtype == np.uint8
    env.close()


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"kicks": [(1.0, 0.5)]}, TypeError, "'kicks' describes the simulation"),
        ({"effects": {"coulomb": False}}, TypeError, "'effects' describes the simulation"),
        ({"observation": "state"}, TypeError, "observation must be \"measured\""),
        ({"task": "juggle"}, ValueError, "task: must be one of"),
        ({"startup": "sometimes"}, ValueError, "startup: must be one of"),
        ({"homing": "magnets"}, ValueError, "homing: must be one of"),
        ({"encoder_zero_counts": 1.5}, TypeError, "encoder_zero_counts: must be an integer"),
        ({"action_timeout_s": 0.01}, ValueError, r"action_timeout_s: must be in \(0, 0.005\)"),
        ({"in_range_rad": 0.9}, ValueError, "in_range_rad: must be in"),
        ({"task": "swingup", "in_range_rad": 0.1}, ValueError, "in_range_rad: only balancing"),
        ({"max_angle_rad": 4.0}, ValueError, "max_angle_rad: must be in"),
        ({"wobble": 1}, TypeError, "unknown keyword argument"),
    ],
)
def test_bad_arguments_name_the_field(kwargs, error, match, tmp_path):
    with pytest.raises(error, match=match):
        cartpend.RigEnv(NOWHERE, log_dir=str(tmp_path), **kwargs)


def test_bad_rig_address_is_named(tmp_path):
    with pytest.raises(ValueError, match="tcp"):
        cartpend.RigEnv("tcp://127.0.0.1:9", log_dir=str(tmp_path))


def test_step_before_reset_raises(tmp_path):
    env = cartpend.RigEnv(NOWHERE, log_dir=str(tmp_path))
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))


def _last_record(log_path: str) -> str:
    """`cartpend-rig log info`'s line on the log's last record (checking the log is intact)."""
    r = subprocess.run([find_tool("cartpend-rig"), "log", "info", log_path], capture_output=True, text=True, timeout=20)
    assert r.returncode == 0 and "corrupt: 0" in r.stdout, r.stdout + r.stderr
    return next(ln for ln in r.stdout.splitlines() if ln.startswith("last record:"))


def _run(env, policy, first_obs):
    """Steps to the episode's end; returns (steps, obs list, rewards, terminated, truncated, last info)."""
    obs, n, seen, rewards = first_obs, 0, [first_obs], []
    while True:
        obs, r, term, trunc, info = env.step(policy(obs))
        n += 1
        seen.append(obs)
        rewards.append(r)
        if term or trunc:
            return n, seen, rewards, term, trunc, info


def _balance(env, policy, attempts=3):
    """Resets and runs `policy` until an episode completes. A stall of this
    shared VM (tens of ms, see rig/README.md) can make the loop hold a stale
    command long enough to lose the pendulum: such an attempt, and only one
    that shows missed deadlines, is run again after the next reset."""
    for attempt in range(attempts):
        obs, _ = env.reset()
        assert env.observation_space.contains(obs)
        n, seen, rewards, term, trunc, info = _run(env, policy, obs)
        stop = info["rig_stop"]
        if stop["kind"] == "completed" or attempt + 1 == attempts:
            return obs, n, seen, rewards, term, trunc, info
        assert stop["deadline_misses"] > 0, f"lost the pendulum without a stall: {stop['reason']}"
        print(f"attempt {attempt + 1}: {stop['reason']} after {stop['deadline_misses']} missed deadlines; again")


def test_lqr_balances_episodes_reset_and_logs_export(virtual_rig, tmp_path):
    env = cartpend.RigEnv(virtual_rig, "balance", log_dir=str(tmp_path), startup="none", episode_length_s=3.0, **TOLERANT)
    lqr = RustPolicy("lqr-current-deadzone")

    def lqr_act(o):
        return lqr.predict(o)[0]

    # 1. The report's LQR, trained nowhere near Python, balances through the env.
    _, n, seen, rewards, term, trunc, info = _balance(env, lqr_act)
    stop = info["rig_stop"]
    assert (term, trunc) == (False, True) and stop["kind"] == "completed", stop["reason"]
    # 3 s at 200 Hz; a stall can skip cycles, and a cycle without a fresh frame asks nothing.
    assert 300 <= n < stop["cycles"] <= 601
    assert all(env.observation_space.contains(o) for o in seen)
    assert all(0.0 <= r <= 1.0 for r in rewards) and np.mean(rewards) > 0.8
    log1 = stop["log_path"]
    assert os.path.basename(log1).startswith("episode-")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1, np.float32))

    # The episode's log exports to the CSV the sim-vs-real workflow reads: one
    # row per rig sample, the acted-on rows are the steps, the last row is the
    # stop cycle.
    out = tmp_path / "e1.csv"
    assert cli_main(["log", "export", log1, "--csv", str(out)]) == 0
    rows = list(csv.DictReader(open(out)))
    assert n <= len(rows) <= stop["log_records"]
    assert int(rows[-1]["cycle"]) <= stop["cycles"] - 1
    assert list(rows[0])[:4] == ["t", "u", "x", "theta"]
    assert sum(int(r["acted"]) for r in rows) - n in (0, 1)
    assert f"cycle {stop['cycles'] - 1}," in _last_record(log1)
    assert ", stop, command 0" in _last_record(log1)

    # 2. A quick reset, then a steady push: the pendulum falls, the task terminates.
    obs, _ = env.reset()
    with pytest.raises(ValueError, match="action: must be finite"):
        env.step(np.array([np.nan], np.float32))
    n2, _, _, term, trunc, info = _run(env, lambda o: np.array([0.3], np.float32), obs)
    assert (term, trunc) == (True, False), info["rig_stop"]["reason"]
    assert "left the policy's operating range" in info["rig_stop"]["reason"] or "soft limit" in info["rig_stop"]["reason"]

    # 3. The next reset waits until the pendulum is back in range (the
    # virtual rig's assistant lifts it); the LQR balances again.
    obs, n3, seen, _, term, trunc, info = _balance(env, lqr_act)
    assert abs(seen[0][2]) <= 0.2
    assert info["rig_stop"]["kind"] == "completed", info["rig_stop"]["reason"]
    assert info["rig_stop"]["log_path"] != log1
    assert env.calibration is not None
    env.close()


def test_full_start_up_homes_to_the_switches_then_balances(tmp_path):
    """The first reset runs the whole start-up. The encoder counts from where
    it powered up (-2500 at the centre), so homing must find the centre: it
    drives to both soft-limit switches, where (as on the report's rig) the
    switch cuts the motor and the assistant pushes the cart back, as a person
    would. Then centring, rest, re-zero, and the assistant lifts the
    pendulum into range; the LQR balances about the centre found."""
    url = ("sim://?initial=0.1,0,3.14159,0&assist=12&encoder_offset=-2500"
           "&on=pivot_damping&set=effects.pivot_damping.pivot_damping_n_m_s_per_rad:0.1"
           # The potentiometer's seam is not exactly where the pendulum hangs.
           "&on=angle_offset&set=effects.angle_offset.angle_offset_rad:0.03")
    stages: list[str] = []
    if True:
        env = cartpend.RigEnv(url, "balance", log_dir=str(tmp_path), startup="full", episode_length_s=2.0,
                              on_stage=stages.append, **TOLERANT)
        lqr = RustPolicy("lqr-current-deadzone")
        obs, n, _, _, _, _, info = _balance(env, lambda o: lqr.predict(o)[0])
        assert stages[:9] == ["CheckSensors", "CheckSigns", "HomePlus", "HomeMinus", "Centre", "WaitAtRest", "ReZero",
                              "WaitInRange", "Ready"]
        zero_counts, _ = env.calibration
        assert abs(zero_counts - -2500) <= 3, zero_counts
        assert info["rig_stop"]["kind"] == "completed", info["rig_stop"]["reason"]
        env.close()


def test_a_policy_trained_in_simulation_steps_the_rig_unchanged(virtual_rig, tmp_path):
    """An SB3 model made on the simulated env predicts on the rig env's observations."""
    from stable_baselines3 import PPO

    sim = gym.make("cartpend/Balance-v0")
    model = PPO("MlpPolicy", sim, n_steps=64, batch_size=64, seed=0, device="cpu")
    model.learn(64)
    env = cartpend.RigEnv(virtual_rig, "cartpend/Balance-v0", log_dir=str(tmp_path), startup="none", episode_length_s=1.0, **TOLERANT)
    model.predict(np.zeros(4, np.float32), deterministic=True)  # warm up torch before the clock runs
    obs, _ = env.reset()
    n, seen, _, term, trunc, info = _run(env, lambda o: model.predict(o, deterministic=True)[0], obs)
    assert info["rig_stop"]["kind"] in ("completed", "terminated"), info["rig_stop"]["reason"]
    assert n > 10 and all(env.observation_space.contains(o) for o in seen)
    env.close()


@pytest.fixture
def ctrl_c_raises():
    """Python's own SIGINT handler for the test: a shell that starts a
    command in the background (`cmd &`, nohup) starts it with SIGINT
    ignored, and Python then installs no KeyboardInterrupt handler, so the
    Ctrl-C would never arrive (the run then completes its 600 s)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_ctrl_c_in_step_stops_the_loop_safely(virtual_rig, tmp_path, ctrl_c_raises):
    # A long episode in virtual time: it cannot end before the Ctrl-C, which
    # comes after 200 steps (not after a real-time delay).
    env = cartpend.RigEnv(virtual_rig, "balance", log_dir=str(tmp_path), startup="none", episode_length_s=600.0, **TOLERANT)
    lqr = RustPolicy("lqr-current-deadzone")
    obs, _ = env.reset()
    timer = None
    steps = 0
    with pytest.raises(KeyboardInterrupt):
        while True:
            obs, _, term, trunc, info = env.step(lqr.predict(obs)[0])
            assert not (term or trunc), f"the episode ended at step {steps + 1} before the Ctrl-C: {info['rig_stop']}"
            steps += 1
            if steps == 200:
                timer = threading.Thread(target=lambda: os.kill(os.getpid(), signal.SIGINT))
                timer.start()
    timer.join()
    assert steps >= 200
    # Ctrl-C lands while step waits for the loop (nearly all of the time):
    # the loop has stopped when KeyboardInterrupt reaches the caller. Had it
    # landed in the caller's own Python code, the loop would hold the last
    # command and stop at the miss limit; close() stops it at once.
    if env._session.running:
        env.close()
    assert not env._session.running
    # The loop zeroed the command in the cycle that saw the stop, and logged
    # it last. (Read from the records: the CSV has one row per sensor sample,
    # and a stop cycle that a stall left without a fresh sample has none.)
    last = _last_record(str(tmp_path / "episode-0001.log"))
    assert ", stop, command 0" in last, last
    t = float(last.split(" t ")[1].split(" s")[0])
    assert 200 * 0.005 <= t < 600.0
    env.close()


def test_virtual_rig_assist_is_checked():
    r = subprocess.run([find_tool("cartpend-rig"), "virtual-rig", "--udp", "127.0.0.1:0", "--assist", "0"],
                       capture_output=True, text=True, timeout=20)
    assert r.returncode != 0 and "--assist: must be a time > 0 s" in r.stdout + r.stderr


@pytest.mark.parametrize(
    "args, match",
    [
        (["--seconds", "nan"], "seconds: must be a finite number"),
        (["--angle-range", "nan"], "--angle-range: must be a finite number"),
        (["--sensor-timeout-periods", "0"], "--sensor-timeout-periods: must be in [1, 100000] periods, got 0"),
        (["--track-sine", "nan,1.5"], "--track-sine amplitude: must be a finite number in (0, 0.3] m"),
        (["--track-sine", "0.15,0.2"], "--track-sine period: must be a finite number in [1,"),
        (["--track-sine", "0.15,1.5", "--policy", "model.zip"], "--track-sine: is for lqr"),
    ],
)
def test_cartpend_deploy_refuses_bad_bounds(args, match, tmp_path, capfd):
    code = cli_main(["deploy", "--rig", "sim://", "--log", str(tmp_path / "x.log"), "--status-every", "0", *args])
    assert code != 0
    assert match in capfd.readouterr().err


@pytest.mark.parametrize("option, value, allowed", [
    ("--max-misses", "5000000000", "[0, 100000] deadlines in a row"),
    ("--max-misses", "-1", "[0, 100000] deadlines in a row"),
    ("--sensor-timeout-periods", "0", "[1, 100000] periods"),
    ("--sensor-timeout-periods", str(2**40), "[1, 100000] periods"),
    ("--encoder-zero", str(2**31), "[-2147483648, 2147483647] counts (the wire's i32)"),
    ("--encoder-zero", str(-(2**70)), "[-2147483648, 2147483647] counts (the wire's i32)"),
])
@pytest.mark.parametrize("route", [["--policy", "lqr"], ["--policy", "model.zip"], ["--python-policy", "--policy", "model.zip"]])
def test_cartpend_deploy_bounds_its_integer_options_on_every_route(option, value, allowed, route, tmp_path, capfd):
    """Issue 34: with --python-policy these went to the binding unchecked (--max-misses 5e9: pyo3's
    bare OverflowError, no option named); forwarded, clap's 'number too large' named no range. Now
    each route refuses them alike through main()'s exit status, before any model is loaded."""
    code = cli_main(["deploy", "--rig", "sim://", "--log", str(tmp_path / "x.log"), "--status-every", "0", *route,
                     f"{option}={value}"])
    err = capfd.readouterr().err
    assert code == 2, err
    assert f"cartpend deploy: error: {option}: must be in {allowed}, got {value}" in err, err
    assert not (tmp_path / "x.log").exists()


@pytest.mark.parametrize("kwargs, error, match", [
    ({"sensor_timeout_periods": -1}, ValueError, r"sensor_timeout_periods: must be in \[1, 100000\] periods, got -1"),
    ({"max_misses": 2**40}, ValueError, r"max_misses: must be in \[0, 100000\] deadlines in a row"),
    ({"max_misses": 4e9}, TypeError, r"max_misses: must be an integer, got 4000000000.0"),
    ({"encoder_zero_counts": 2**70}, ValueError, r"encoder_zero_counts: must be in \[-2147483648, 2147483647\]"),
    ({"realtime_priority": 2**40}, ValueError, r"realtime_priority: must be in \[0, 99\]"),
    ({"episode_length_s": 1e300}, ValueError, r"episode_length_s: must be in \(0, 604800\] s"),
])
def test_rig_env_options_name_their_field_instead_of_a_bare_overflow_error(kwargs, error, match, tmp_path):
    """Issue 34: these raised a bare OverflowError (the Rust session's integer conversion), and
    max_misses=4e9 turned the miss stop off."""
    with pytest.raises(error, match=match):
        cartpend.RigEnv("sim://", log_dir=str(tmp_path), verbose=False, **kwargs)


def test_rig_env_refuses_a_zero_sensor_timeout(tmp_path):
    with pytest.raises(ValueError, match="sensor_timeout_periods: must be"):
        cartpend.RigEnv("sim://", log_dir=str(tmp_path), sensor_timeout_periods=0)


def _log_meta(log_path: str) -> dict[str, str]:
    """The `key = value` header of `cartpend-rig log info`."""
    r = subprocess.run([find_tool("cartpend-rig"), "log", "info", log_path], capture_output=True, text=True, timeout=20)
    assert r.returncode == 0, r.stderr
    return dict(ln.split(" = ", 1) for ln in r.stdout.splitlines() if " = " in ln)


def test_the_rig_host_runs_on_the_profiles_nominal_values_not_a_randomized_draw(virtual_rig, tmp_path):
    """Issue 13: with a `[randomize]` table in the profile, RigSession took the
    host's model from a random draw (encoder scale, pot gain, period): the
    host must convert and time with the nominal values."""
    profile = _core.Profile.builtin("report-rig")
    profile.set_randomize("rig.pot_rad_per_v", 0.2, 0.3)
    env = cartpend.RigEnv(virtual_rig, "balance", profile=profile, log_dir=str(tmp_path), startup="none",
                          episode_length_s=0.1, **TOLERANT)
    env.reset()
    while not any(env.step(np.zeros(1, np.float32))[2:4]):
        pass
    env.close()
    meta = _log_meta(str(tmp_path / "episode-0001.log"))
    assert float(meta["pot_rad_per_v"]) == 0.314, meta


def test_rig_envs_on_one_log_dir_never_write_over_each_others_logs(tmp_path):
    """Issue 34: each new RigEnv started at episode-0001.log again, over the last one's log. Two
    envs open at once on one directory, and a third after them, each get logs of their own,
    numbered after the ones there; an earlier log is left as it was."""
    (tmp_path / "episode-0001.log").write_bytes(b"an earlier run's log")
    make = lambda: cartpend.RigEnv("sim://?initial=0,0,0.05,0", "balance", log_dir=str(tmp_path), startup="none",
                                   episode_length_s=0.05, **TOLERANT)
    a, b = make(), make()
    a.reset()
    b.reset()  # while a's episode runs
    for env in (a, b):
        while not any(env.step(np.zeros(1, np.float32))[2:4]):
            pass
        env.close()
    c = make()
    c.reset()
    while not any(c.step(np.zeros(1, np.float32))[2:4]):
        pass
    c.close()
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"episode-{n:04}.log" for n in range(1, 5)]
    assert (tmp_path / "episode-0001.log").read_bytes() == b"an earlier run's log"
    for n in (2, 3, 4):
        assert float(_log_meta(str(tmp_path / f"episode-{n:04}.log"))["period_s"]) == 0.005


@pytest.mark.parametrize("kwargs, field", [
    ({"max_misses": 2**40}, "max_misses"),
    ({"sensor_timeout_periods": -1}, "sensor_timeout_periods"),
    ({"encoder_zero_counts": 2**70}, "encoder_zero_counts"),
    ({"rt_priority": 2**40}, "rt_priority"),
    ({"max_misses": 1.5}, "max_misses"),
])
def test_the_deploy_binding_names_the_field_of_an_integer_out_of_its_type(kwargs, field, tmp_path):
    """Issue 34 (a low left last time): `_core.deploy_policy` called directly raised pyo3's bare
    OverflowError, naming nothing; the CLI and RigEnv check before calling it, the binding now too."""
    from cartpend import _core

    with pytest.raises(ValueError, match=rf"^{field}: must be an integer in \["):
        _core.deploy_policy("sim://", 0.1, str(tmp_path / "x.log"), lambda obs: 0.0, **kwargs)
    assert not (tmp_path / "x.log").exists()
