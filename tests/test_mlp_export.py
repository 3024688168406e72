"""Issue 10, deployment without Python in the loop: `cartpend export` writes an
SB3 MLP policy to JSON, the rig crate evaluates it in Rust (`_core.MlpPolicy`),
and it gives SB3's `predict(obs, deterministic=True)` on random observations."""

from __future__ import annotations

import csv
import json
import math
import os
import pickle

import gymnasium as gym
import numpy as np
import pytest
import torch

import cartpend
from cartpend import _core
from cartpend.cli import main as cli_main
from cartpend import evaluate as ev
from cartpend import policies as bundle
from cartpend._config import load_profile
from cartpend.policies import FORMAT, PythonPolicy, export_policy, wrap_angle
from conftest import serve_virtual_rig

N_OBS = 10_000
TOL = 1e-5


def _perturb(model, seed: int, scale: float) -> None:
    """Random weights: an untrained SB3 actor's last layer is near zero (gain
    0.01), which would make any pipeline look right."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(scale * torch.randn(p.shape, generator=g))


def make_bundle(tmp_path, algo: str, *, vecnormalize: bool, env_id="cartpend/Balance-v0", task="balance",
                actuation="current", net_arch=(16, 16), seed=0, env_kwargs=None, model_kwargs=None, **algo_kwargs):
    """A model bundle as `cartpend train` writes it (MODEL.zip, MODEL.json, MODEL.vecnormalize.pkl), untrained."""
    import sb3_contrib
    import stable_baselines3 as sb3
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    kwargs = {"actuation": actuation, **(env_kwargs or {})}
    env = gym.make(env_id, **kwargs)
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC, "tqc": sb3_contrib.TQC}[algo]
    extra = {**({"buffer_size": 100} if algo in ("sac", "tqc") else {}), **(model_kwargs or {})}
    model = cls("MlpPolicy", env, policy_kwargs={"net_arch": list(net_arch), **algo_kwargs}, device="cpu", seed=seed, **extra)
    _perturb(model, seed, 0.3)
    path = tmp_path / f"{algo}.zip"
    model.save(path)
    vn_name = None
    if vecnormalize:
        rng = np.random.default_rng(seed)
        vn = VecNormalize(DummyVecEnv([lambda: gym.make(env_id, **kwargs)]), clip_obs=3.0)
        w = env.observation_space.shape[0]
        vn.obs_rms.mean = rng.normal(0, 0.3, w)
        vn.obs_rms.var = rng.uniform(0.01, 4.0, w)
        vn_name = f"{algo}.vecnormalize.pkl"
        vn.save(str(tmp_path / vn_name))
    meta = {"algo": algo, "env_id": env_id, "task": task, "actuation": actuation, "env_kwargs": kwargs, "vecnormalize": vn_name}
    path.with_suffix(".json").write_text(json.dumps(meta))
    env.close()
    return path, model, meta


def random_obs(space, n: int, seed: int = 1) -> np.ndarray:
    """Uniform in the observation box, float32, as the env gives it."""
    rng = np.random.default_rng(seed)
    return rng.uniform(space.low, space.high, size=(n, space.shape[0])).astype(np.float32)


def load_vecnormalize(path):
    """The bundle's VecNormalize object itself (SB3's, with no env), or None."""
    meta = json.loads(path.with_suffix(".json").read_text())
    if not meta["vecnormalize"]:
        return None
    with open(path.parent / meta["vecnormalize"], "rb") as f:
        return pickle.load(f)


def sb3_actions(model, path, obs: np.ndarray) -> np.ndarray:
    """SB3's own: VecNormalize's normalize_obs, then predict(deterministic=True)."""
    vn = load_vecnormalize(path)
    x = vn.normalize_obs(obs) if vn is not None else obs
    a, _ = model.predict(x, deterministic=True)
    return np.asarray(a, dtype=np.float64).reshape(-1)


@pytest.mark.parametrize("algo", ["ppo", "sac", "tqc"])
@pytest.mark.parametrize("vecnormalize", [False, True], ids=["raw", "vecnormalize"])
def test_exported_policy_matches_sb3_predict(tmp_path, algo, vecnormalize):
    path, model, meta = make_bundle(tmp_path, algo, vecnormalize=vecnormalize, seed=3)
    out = export_policy(path)
    assert out.name == f"{algo}.policy.json"
    d = json.loads(out.read_text())
    assert d["format"] == FORMAT and d["version"] == 1
    assert (d["normalization"] is not None) == vecnormalize
    assert d["action"]["squash"] == ("none" if algo == "ppo" else "tanh")
    assert d["command"] == {"units": "normalized", "scale": 12.0}
    obs = random_obs(model.observation_space, N_OBS)
    want = sb3_actions(model, path, obs)
    got = _core.MlpPolicy(str(out)).actions(obs)
    assert got.shape == (N_OBS,)
    err = np.abs(got - want)
    assert err.max() <= TOL, f"max |rust - sb3| = {err.max():.3g} at obs {obs[err.argmax()]}"
    # The comparison means something: most actions are not at the box's edges,
    # and they vary.
    inside = np.mean(np.abs(want) < 0.99)
    assert inside > 0.3, inside
    assert np.std(want) > 0.1


@pytest.mark.parametrize("algo", ["sac", "tqc"])
def test_gsde_sac_exports_with_its_clamped_mean_and_matches_sb3_predict(tmp_path, algo):
    """SAC and TQC with gSDE (the default recipes, sac.yml and tqc.yml): the mean passes SB3's
    Hardtanh(+-clip_mean) before the tanh; the file says so and the Rust MLP applies it."""
    path, model, meta = make_bundle(tmp_path, algo, vecnormalize=True, seed=4, clip_mean=2.0,
                                    model_kwargs={"use_sde": True})
    assert model.policy.actor.use_sde
    d = json.loads(export_policy(path).read_text())
    assert d["action"]["clip_mean"] == 2.0
    obs = random_obs(model.observation_space, N_OBS)
    want = sb3_actions(model, path, obs)
    got = _core.MlpPolicy(str(path.with_name(f"{algo}.policy.json"))).actions(obs)
    assert np.max(np.abs(got - want)) <= TOL
    # the clamp is reached for a third of these (a file without it would differ there), and
    # a third are well inside it
    clamped = np.mean(np.abs(want) >= np.tanh(2.0) - 1e-6)
    inside = np.mean(np.abs(want) < np.tanh(2.0) - 0.05)
    assert clamped > 0.1 and inside > 0.2 and np.std(want) > 0.1, (clamped, inside)


def test_the_loop_path_clips_readings_and_scales_to_the_amplifier_command(tmp_path):
    path, model, meta = make_bundle(tmp_path, "ppo", vecnormalize=True, seed=5)
    p = _core.MlpPolicy(str(export_policy(path)))
    py = PythonPolicy(bundle.load(path))
    rng = np.random.default_rng(2)
    # Readings inside the bounds, and beyond them (clipped to the bounds, the
    # angle wrapped, as the env's observer does).
    readings = rng.uniform([-2, -20, -4, -80], [2, 20, 4, 80], size=(300, 4))
    rust = np.array([p.act(list(r)) for r in readings])
    python = np.array([py(list(r)) for r in readings])
    assert np.max(np.abs(rust - python)) <= TOL * 12.0
    assert np.max(np.abs(rust)) <= 12.0 and np.std(rust) > 1.0
    clipped = np.clip(readings, -np.array([1.0, 10.0, math.pi, 50.0]), [1.0, 10.0, math.pi, 50.0])
    clipped[:, 2] = [wrap_angle(t) for t in readings[:, 2]]
    again = np.array([p.act(list(r)) for r in clipped])
    np.testing.assert_array_equal(rust, again)
    assert p.actuation == "current" and p.obs_width == 4 and p.operating_range_rad == 0.5


def test_swingup_trig_layout_and_relu_sac_in_physical_units(tmp_path):
    path, model, meta = make_bundle(tmp_path, "sac", vecnormalize=True, env_id="cartpend/SwingUp-v0", task="swingup",
                                    env_kwargs={"action_units": "physical"}, seed=7)
    out = export_policy(path, tmp_path / "swing.json")
    d = json.loads(out.read_text())
    assert d["observation"]["layout"] == "trig" and d["observation"]["width"] == 5
    assert d["command"] == {"units": "physical", "scale": 1.0} and d["action"]["high"] == [12.0]
    assert d["operating_range_rad"] == pytest.approx(math.pi)
    obs = random_obs(model.observation_space, N_OBS)
    got = _core.MlpPolicy(str(out)).actions(obs)
    want = sb3_actions(model, path, obs)
    assert np.max(np.abs(got - want)) <= TOL * 12.0  # actions in A here
    py = PythonPolicy(bundle.load(path))
    p = _core.MlpPolicy(str(out))
    for r in np.random.default_rng(0).uniform([-1, -5, -4, -20], [1, 5, 4, 20], size=(50, 4)):
        assert p.act(list(r)) == pytest.approx(py(list(r)), abs=TOL * 12.0)


def test_track_exports_with_its_reference_and_the_loop_writes_it_at_the_env_time(tmp_path):
    """Track's observation ends with x_ref(t) and dx_ref/dt: the file carries the reference,
    the Rust policy matches predict, and fed only the readings of a simulated run (one call
    per period, as the loop) it builds the env's own observations, reference included."""
    kwargs = {"observation": "estimate", "reference_amplitude_m": 0.15, "reference_period_s": 6.0}
    path, model, meta = make_bundle(tmp_path, "ppo", vecnormalize=True, env_id="cartpend/Track-v0", task="track",
                                    env_kwargs=kwargs, seed=4)
    out = export_policy(path, tmp_path / "track.json")
    d = json.loads(out.read_text())
    assert d["observation"]["reference"] == {"amplitude_m": 0.15, "period_s": 6.0} and d["observation"]["width"] == 6
    obs = random_obs(model.observation_space, N_OBS)
    assert np.max(np.abs(_core.MlpPolicy(str(out)).actions(obs) - sb3_actions(model, path, obs))) <= TOL
    p = _core.MlpPolicy(str(out))
    env = gym.make("cartpend/Track-v0", **kwargs, kicks=[(0.3, 0.4)]).unwrapped
    o, _ = env.reset(seed=2)
    p.reset()
    pol = bundle.load(path)
    xref = []
    for _ in range(300):
        u = p.act(list(env.reading))
        np.testing.assert_allclose(p.last_observation(), o, rtol=0, atol=1e-6)
        xref.append(o[4])
        assert u == pytest.approx(float(np.clip(pol.predict(o)[0], -1, 1)) * 12.0, abs=TOL * 12.0)
        o, _r, term, trunc, _ = env.step(np.array([u / 12.0], np.float32))
        if term or trunc:
            break
    assert len(xref) > 50 and max(xref) > 0.05  # the reference moved under the comparison
    with pytest.raises(ValueError, match="reference entries are written by the Rust loop only"):
        PythonPolicy(pol)


def test_export_refuses_what_it_cannot_run(tmp_path):
    path, _, meta = make_bundle(tmp_path, "ppo", vecnormalize=False)
    side = path.with_suffix(".json")
    # a model of 4 inputs whose MODEL.json claims a 4-reading history (20 entries)
    for kwargs, msg in [({"observation": "history", "history_length": 4}, r"the model takes \(4,\), the env cartpend/Balance-v0 gives \(20,\)"),
                        ({"observation": "state"}, '"state"')]:
        side.write_text(json.dumps({**meta, "env_kwargs": {**meta["env_kwargs"], **kwargs}}))
        with pytest.raises(ValueError, match=msg):
            export_policy(path)
    side.write_text(json.dumps({**meta, "algo": "a2c"}))
    with pytest.raises(ValueError, match="algo"):
        export_policy(path)
    side.write_text(json.dumps({**meta, "vecnormalize": "missing.pkl"}))
    with pytest.raises(ValueError, match="vecnormalize file .*missing.pkl does not exist"):
        export_policy(path)
    side.write_text(json.dumps({**meta, "env_id": "cartpend/Track-v0", "task": "track"}))
    with pytest.raises(ValueError, match=r"the model takes \(4,\), the env cartpend/Track-v0 gives \(6,\)"):
        export_policy(path)
    side.write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="meta file"):
        export_policy(path, side)
    with pytest.raises(ValueError, match="does not exist"):
        export_policy(tmp_path / "nope.zip")


def test_rust_loader_names_the_bad_field(tmp_path):
    path, _, _ = make_bundle(tmp_path, "ppo", vecnormalize=False)
    d = json.loads(export_policy(path).read_text())
    bad = tmp_path / "bad.json"
    d["layers"][1]["weight"][3][2] = float("nan")
    bad.write_text(json.dumps(d))  # Python writes a bare NaN
    with pytest.raises(ValueError, match=r"layers\[1\]\.weight\[3\]\[2\]: must be a finite number, got NaN"):
        _core.MlpPolicy(str(bad))
    d["layers"][1]["weight"][3][2] = 0.0
    d["version"] = 7
    bad.write_text(json.dumps(d))
    with pytest.raises(ValueError, match="version: this build reads version 1, the file is version 7"):
        _core.MlpPolicy(str(bad))


def test_cli_export_writes_the_file_and_has_help(tmp_path, capsys):
    path, _, _ = make_bundle(tmp_path, "ppo", vecnormalize=True)
    with pytest.raises(SystemExit) as e:
        cli_main(["export", "--help"])
    assert e.value.code == 0 and "MODEL.zip" in capsys.readouterr().out
    out = tmp_path / "p.json"
    assert cli_main(["export", str(path), "--out", str(out)]) == 0
    assert _core.MlpPolicy(str(out)).name == "mlp:p"
    assert cli_main(["export", str(tmp_path / "nope.zip")]) == 2
    assert "does not exist" in capsys.readouterr().err


def lqr_as_mlp(tmp_path, vecnormalize: bool):
    """A PPO whose actor is the report's LQR (lqr-current-unfiltered, linear:
    u = g . obs A), so a deployment of it balances and lasts its full time."""
    path, model, meta = make_bundle(tmp_path, "ppo", vecnormalize=vecnormalize, net_arch=())
    c = _core.Controller("lqr-current-unfiltered")
    g = np.array([c.command(list(e)) for e in np.eye(4)]) / 12.0
    vn = load_vecnormalize(path)
    with torch.no_grad():
        lin = model.policy.action_net
        if vn is None:
            lin.weight[:] = torch.tensor(g, dtype=torch.float32).reshape(1, 4)
            lin.bias.zero_()
        else:  # undo the normalisation inside the layer: g . x = g . (std z + mean)
            std = np.sqrt(vn.obs_rms.var + vn.epsilon)
            lin.weight[:] = torch.tensor(g * std, dtype=torch.float32).reshape(1, 4)
            lin.bias[:] = float(g @ vn.obs_rms.mean)
    model.save(path)
    return path


def _log_rows(tmp_path, log):
    out = tmp_path / "run.csv"
    assert cli_main(["log", "export", str(log), "--csv", str(out)]) == 0
    return list(csv.DictReader(open(out)))


def test_cartpend_deploy_runs_the_exported_mlp_in_rust(tmp_path, capfd):
    path = lqr_as_mlp(tmp_path, vecnormalize=True)
    # For the check below: the same export the deploy makes on the fly.
    mlp = _core.MlpPolicy(str(export_policy(path, tmp_path / "check.json")))
    log = tmp_path / "run.log"
    with serve_virtual_rig("--initial", "0,0,0.05,0") as url:
        code = cli_main(["deploy", "--policy", str(path), "--rig", url, "--seconds", "3", "--log", str(log),
                         "--status-every", "0", "--sensor-timeout-periods", "100", "--max-misses", "100000"])
    out = capfd.readouterr().out  # cartpend-rig's own output
    assert code == 0, out
    assert "deploying mlp:ppo" in out
    rows = _log_rows(tmp_path, log)
    acted = [r for r in rows if r["acted"] == "1" and r["stop"] == "0"]
    assert len(acted) > 100
    # Every command the loop sent is the Rust MLP's for the reading it saw
    # (to the set-point code's resolution), and it is not trivially zero.
    sent = np.array([float(r["u_sent"]) for r in acted])
    want = np.array([mlp.act([float(r[k]) for k in ("x", "x_dot", "theta", "theta_dot")]) for r in acted])
    assert np.max(np.abs(sent - np.clip(want, -12, 12))) < 0.01
    assert np.max(np.abs(sent)) > 0.05
    assert max(abs(float(r["theta"])) for r in rows) < 0.5


def test_python_policy_fallback_applies_vecnormalize(tmp_path):
    """--python-policy feeds predict the normalised observation: the LQR
    folded behind VecNormalize only balances if it does."""
    path = lqr_as_mlp(tmp_path, vecnormalize=True)
    mlp = _core.MlpPolicy(str(export_policy(path, tmp_path / "check.json")))
    log = tmp_path / "py.log"
    with serve_virtual_rig("--initial", "0,0,0.05,0") as url:
        code = cli_main(["deploy", "--policy", str(path), "--python-policy", "--rig", url, "--seconds", "2", "--log", str(log),
                         "--status-every", "0", "--sensor-timeout-periods", "100", "--max-misses", "100000"])
    assert code in (0, 2)  # 2: a safety stop (the Python path can miss deadlines on a stalling VM); the commands are what count
    acted = [r for r in _log_rows(tmp_path, log) if r["acted"] == "1" and r["stop"] == "0"]
    assert len(acted) > 50
    sent = np.array([float(r["u_sent"]) for r in acted])
    want = np.array([mlp.act([float(r[k]) for k in ("x", "x_dot", "theta", "theta_dot")]) for r in acted])
    assert np.max(np.abs(sent - np.clip(want, -12, 12))) < 0.01


def test_deploy_refuses_a_policy_for_another_drive(tmp_path):
    path, _, _ = make_bundle(tmp_path, "ppo", vecnormalize=False, actuation="voltage")
    out = export_policy(path)
    with pytest.raises(ValueError, match="trained for the voltage drive"):
        _core.deploy_policy("udp://127.0.0.1:9", 1.0, str(tmp_path / "x.log"), _core.MlpPolicy(str(out)))
    with pytest.raises(ValueError, match="actuation: the model was trained for the voltage drive"):
        cli_main_raising(["deploy", "--policy", str(path), "--python-policy", "--rig", "udp://127.0.0.1:9", "--log", str(tmp_path / "y.log")])


def cli_main_raising(argv):
    """The subcommand's run, with its errors raised rather than printed."""
    from cartpend.cli import build_parser

    args = build_parser().parse_args(argv)
    return args._run(args)


def test_a_narrowed_command_range_is_the_exported_command_scale(tmp_path):
    """A voltage SAC bundle trained with command_range=18: the file scales actions by 18 V,
    the Rust loop commands what the env would (clip(action) x 18 V, never beyond), and an env
    at the full range is refused by name."""
    path, model, meta = make_bundle(tmp_path, "sac", vecnormalize=True, actuation="voltage",
                                    env_kwargs={"observation": "estimate", "command_range": 18.0}, seed=6)
    d = json.loads(export_policy(path, tmp_path / "narrow.json").read_text())
    assert d["command"] == {"units": "normalized", "scale": 18.0}
    rig = load_profile("report-rig")
    rig.actuation = "voltage"  # the rig's amplifier runs in the policy's mode
    (tmp_path / "volt.toml").write_text(rig.to_toml())
    p = _core.MlpPolicy(str(tmp_path / "narrow.json"), str(tmp_path / "volt.toml"))
    pol = bundle.load(path)
    env = gym.make("cartpend/Balance-v0", **meta["env_kwargs"], kicks=[(0.2, 0.5)]).unwrapped
    o, _ = env.reset(seed=1)
    p.reset()
    commands = []
    for _ in range(100):
        u = p.act(list(env.reading))
        np.testing.assert_allclose(p.last_observation(), o, rtol=0, atol=1e-6)
        assert u == pytest.approx(float(np.clip(pol.predict(o)[0], -1, 1)) * 18.0, abs=TOL * 36.0)
        commands.append(u)
        o, _r, term, trunc, _ = env.step(np.array([u / 18.0], np.float32))
        if term or trunc:
            break
    assert max(map(abs, commands)) <= 18.0 and np.std(commands) > 1.0
    full = gym.make("cartpend/Balance-v0", actuation="voltage", observation="estimate")
    with pytest.raises(ValueError, match="trained with command_range=18.0, the env has command_range=36.0"):
        pol.check_env(full.observation_space, full.action_space, command_range=full.unwrapped.task.spec.command_range)
    # and the other way round: a policy trained at the amplifier's range, given a narrowed env
    (tmp_path / "wide").mkdir()
    wide, _, _ = make_bundle(tmp_path / "wide", "sac", vecnormalize=False, actuation="voltage",
                             env_kwargs={"observation": "estimate"}, seed=6)
    narrow = gym.make("cartpend/Balance-v0", actuation="voltage", observation="estimate", command_range=18.0)
    with pytest.raises(ValueError, match="trained with command_range=36.0, the BalanceEnv has command_range=18.0"):
        cartpend.policies.PolicyActor(bundle.load(wide)).check(narrow)


def test_export_refuses_an_output_that_is_one_of_its_inputs_and_writes_through_a_rename(tmp_path, capsys, monkeypatch):
    """Issue 34: `cartpend export m.zip --out m.zip` replaced the model. The model, its meta and its
    VecNormalize file (by any name that reaches them, a link too) are refused as --out, and the file
    is written beside the target and renamed over it: a failed write leaves the earlier one whole."""
    path, _, meta = make_bundle(tmp_path, "ppo", vecnormalize=True)
    inputs = {p: p.read_bytes() for p in (path, path.with_suffix(".json"), tmp_path / meta["vecnormalize"])}
    (tmp_path / "alias.zip").symlink_to(path)
    for out, what in [(path, "is the model,"), (path.with_suffix(".json"), "the model's meta file"),
                      (tmp_path / meta["vecnormalize"], "VecNormalize file"), (tmp_path / "alias.zip", "is the model,")]:
        assert cli_main(["export", str(path), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "--out:" in err and what in err and "choose another output file" in err, err
    assert {p: p.read_bytes() for p in inputs} == inputs
    out = tmp_path / "ppo.policy.json"
    out.write_text("earlier")
    def disk_full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", disk_full)
    with pytest.raises(OSError, match="No space left"):
        export_policy(path, out)
    assert out.read_text() == "earlier" and [p.name for p in tmp_path.glob("*.part")] == []
    monkeypatch.undo()
    export_policy(path, out)
    assert json.loads(out.read_text())["format"] == FORMAT
    assert oct(out.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def test_eval_refuses_a_json_output_that_is_its_policy_or_profile(tmp_path, capsys):
    prof = tmp_path / "rig.toml"
    prof.write_text(cartpend.Profile.builtin("report-rig").to_toml())
    before = prof.read_text()
    assert cli_main(["eval", "lqr", "--profile", str(prof), "--json", str(prof), "--starts", "1", "--seconds", "0.1"]) == 2
    assert "--json:" in capsys.readouterr().err and prof.read_text() == before
    pol = tmp_path / "lqr.policy.json"
    pol.write_text("{}")
    assert cli_main(["eval", str(pol), "--json", str(pol)]) == 2
    assert "is the policy" in capsys.readouterr().err and pol.read_text() == "{}"
