"""Issue 10: recipes, the policy bundle, the evaluation protocol, `cartpend train` / `eval`."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from cartpend import evaluate as ev
from cartpend import policies as policy_mod
from cartpend import recipes
from cartpend.cli import main as cli_main


# -- recipes
def test_every_shipped_recipe_loads_for_every_task_it_names():
    import yaml

    algos = sorted(p.stem for p in recipes.HERE.glob("*.yml") if p.stem != "randomize")
    assert {"ppo", "sac", "tqc"} <= set(algos), algos
    for algo in algos:
        keys = yaml.safe_load((recipes.HERE / f"{algo}.yml").read_text())
        # TASK (the default recipe) or TASK@NAME (a named one)
        entries = [(k.partition("@")[0], k.partition("@")[2] or "default") for k in keys]
        for (task, name), actuation, randomized in itertools.product(entries, recipes.ACTUATIONS, (False, True)):
            r = recipes.load(algo, task, actuation=actuation, randomized=randomized, name=name)
            assert r.n_envs >= 1 and r.n_timesteps >= 1 and r.eval["every_steps"] >= 1


def test_overrides_reach_the_recipe_and_schedules_decay():
    r = recipes.load("ppo", "balance", [recipes.parse_override("gamma=0.995"),
                                        recipes.parse_override("policy_kwargs.net_arch=[32, 32]"),
                                        recipes.parse_override("learning_rate=lin_2e-4")])
    assert r.algo_kwargs["gamma"] == 0.995
    assert r.algo_kwargs["policy_kwargs"]["net_arch"] == [32, 32]
    lr = r.algo_kwargs["learning_rate"]
    assert lr(1.0) == pytest.approx(2e-4) and lr(0.5) == pytest.approx(1e-4)
    assert r.record["learning_rate"] == "lin_2e-4"


@pytest.mark.parametrize("override, match", [
    ("gama=0.9", "unknown hyperparameter 'gama'"),
    ("eval.every=5", "eval.every: unknown key"),
    ("n_envs=0", "n_envs: must be an int >= 1"),
    ("gamma=.nan", "gamma: must be finite"),
    ("learning_rate=lin_x", "'lin_X' needs a number"),
])
def test_bad_overrides_name_the_key(override, match):
    with pytest.raises(ValueError, match=match):
        recipes.load("ppo", "balance", [recipes.parse_override(override)])


def _recipe_file(tmp_path, monkeypatch, text: str) -> None:
    (tmp_path / "ppo.yml").write_text(text)
    monkeypatch.setattr(recipes, "HERE", tmp_path)


BY_DRIVE = """
balance:
  n_timesteps: 1000
  gamma: 0.99
  env_kwargs: {observation: estimate, episode_length_s: 30.0}
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.0}
  by_actuation:
    voltage:
      gamma: 0.995
      env_kwargs: {episode_length_s: 10.0}
      policy_kwargs: {log_std_init: -2.0}
"""


def test_by_actuation_values_replace_the_tasks_for_that_drive_only(tmp_path, monkeypatch):
    _recipe_file(tmp_path, monkeypatch, BY_DRIVE)
    cur = recipes.load("ppo", "balance")
    volt = recipes.load("ppo", "balance", actuation="voltage")
    assert cur.actuation == "current" and volt.actuation == "voltage"
    assert cur.algo_kwargs["gamma"] == 0.99 and volt.algo_kwargs["gamma"] == 0.995
    # nested mappings are merged key by key: what the drive does not name stays the task's
    assert cur.env_kwargs == {"observation": "estimate", "episode_length_s": 30.0}
    assert volt.env_kwargs == {"observation": "estimate", "episode_length_s": 10.0}
    assert volt.algo_kwargs["policy_kwargs"] == {"net_arch": [64, 64], "log_std_init": -2.0}
    assert "by_actuation" not in volt.record and volt.record["gamma"] == 0.995
    # --set applies after the drive's values
    assert recipes.load("ppo", "balance", [("gamma", 0.9)], actuation="voltage").algo_kwargs["gamma"] == 0.9


@pytest.mark.parametrize("text, actuation, match", [
    (BY_DRIVE, "torque", "actuation: allowed current, voltage; got 'torque'"),
    (BY_DRIVE.replace("    voltage:", "    volts:"), "current", "by_actuation.volts: unknown drive; allowed: current, voltage"),
    ("balance:\n  by_actuation: [voltage]\n", "current", "by_actuation must be a mapping"),
    ("balance:\n  by_actuation: {voltage: 3}\n", "voltage", "by_actuation.voltage must be a mapping"),
    ("balance:\n  by_actuation: {voltage: {bogus: 1}}\n", "voltage", "unknown hyperparameter 'bogus'"),
])
def test_bad_by_actuation_entries_are_named(tmp_path, monkeypatch, text, actuation, match):
    _recipe_file(tmp_path, monkeypatch, text)
    with pytest.raises(ValueError, match=match):
        recipes.load("ppo", "balance", actuation=actuation)


def test_a_recipe_loaded_for_one_drive_cannot_train_the_other():
    from cartpend.training import TrainSpec

    with pytest.raises(ValueError, match="loaded for the current drive, the training is on voltage"):
        TrainSpec(recipe=recipes.load("ppo", "balance"), actuation="voltage")


RANDOMIZED = BY_DRIVE + """  randomized:
    n_timesteps: 2000
    env_kwargs: {observation: history, history_length: 8}
"""


def test_the_shipped_randomized_recipe_observes_a_history():
    r = recipes.load("ppo", "balance", randomized=True)  # the shipped file: a history for randomized training
    assert r.randomized and r.env_kwargs["observation"] == "history" and r.env_kwargs["history_length"] == 8
    assert recipes.load("ppo", "balance").env_kwargs["observation"] == "estimate"


def test_randomized_values_merge_after_by_actuation(tmp_path, monkeypatch):
    _recipe_file(tmp_path, monkeypatch, RANDOMIZED)
    volt = recipes.load("ppo", "balance", actuation="voltage", randomized=True)
    assert volt.n_timesteps == 2000 and volt.algo_kwargs["gamma"] == 0.995
    assert volt.env_kwargs == {"observation": "history", "history_length": 8, "episode_length_s": 10.0}
    assert "randomized" not in volt.record
    plain = recipes.load("ppo", "balance", actuation="voltage")
    assert plain.n_timesteps == 1000 and plain.env_kwargs == {"observation": "estimate", "episode_length_s": 10.0}
    assert "randomized" not in plain.record
    # --set applies after both
    assert recipes.load("ppo", "balance", [("n_timesteps", 5)], randomized=True).n_timesteps == 5


@pytest.mark.parametrize("text, match", [
    ("balance:\n  randomized: [1]\n", "randomized must be a mapping"),
    ("balance:\n  randomized: {by_actuation: {voltage: {gamma: 0.9}}}\n", "randomized.by_actuation: not allowed"),
    ("balance:\n  randomized: {bogus: 1}\n", "unknown hyperparameter 'bogus'"),
])
def test_bad_randomized_entries_are_named(tmp_path, monkeypatch, text, match):
    _recipe_file(tmp_path, monkeypatch, text)
    with pytest.raises(ValueError, match=match):
        recipes.load("ppo", "balance", randomized=True)


def test_a_recipe_loaded_without_randomized_values_cannot_train_randomized():
    from cartpend.training import TrainSpec

    with pytest.raises(ValueError, match="recipe was loaded with randomized=False, the training has randomize=True"):
        TrainSpec(recipe=recipes.load("ppo", "balance"), randomize=True)


def test_unknown_algo_or_task_recipe_is_refused():
    with pytest.raises(ValueError, match="no recipes for 'a2c'"):
        recipes.load("a2c", "balance")
    with pytest.raises(ValueError, match="no recipe for 'track'"):
        recipes.load("sac", "track")
    with pytest.raises(ValueError, match="expected key=value"):
        recipes.parse_override("gamma")


def test_cli_train_rejects_an_unknown_hyperparameter(capsys):
    assert cli_main(["train", "--set", "bogus=1", "--show-recipe"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_show_recipe_prints_the_overridden_values(capsys):
    assert cli_main(["train", "--algo", "sac", "--set", "batch_size=64", "--show-recipe"]) == 0
    out = capsys.readouterr().out
    assert "sac/balance/current" in out and "batch_size: 64" in out


# -- evaluation protocol
def test_wilson_interval_matches_closed_form_cases():
    lo, hi = ev.wilson_interval(20, 20)
    assert lo == pytest.approx(0.8389, abs=1e-3) and hi == 1.0
    lo, hi = ev.wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.1611, abs=1e-3)
    lo, hi = ev.wilson_interval(10, 20)
    assert lo == pytest.approx(0.2993, abs=1e-3) and hi == pytest.approx(0.7007, abs=1e-3)


def test_protocol_starts_are_random_stated_and_reproducible():
    p = ev.Protocol.for_task("balance", starts=50)
    s = np.array(p.draw_starts())
    assert s.shape == (51, 4) and np.allclose(s[0], [0, 0, 0.2, 0])
    assert np.all(np.abs(s[1:]) <= np.array(p.box)) and np.std(s[1:, 2]) > 0.05
    assert np.array_equal(s, np.array(ev.Protocol.for_task("balance", starts=50).draw_starts()))
    assert not np.array_equal(s, np.array(ev.Protocol.for_task("balance", starts=50, seed=3).draw_starts()))
    assert len(set(p.run_seeds())) == 51


@pytest.mark.parametrize("field, value", [("seconds", math.nan), ("seconds", 0.0), ("starts", -1), ("box", (0.1, 0.1, math.inf, 0.1))])
def test_protocol_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        ev.Protocol.for_task("balance", **{field: value})


def test_lqr_balances_every_protocol_start_and_a_dead_policy_none():
    p = ev.Protocol.for_task("balance", starts=6, seconds=12.0)
    lqr, runs = ev.evaluate_actor(policy_mod.ControllerActor("lqr-current-deadzone", "current", None), p)
    assert lqr.successes == lqr.runs == 7 and lqr.ci95[0] > 0.5
    assert 0 < lqr.rms_theta_rad < 0.05 and lqr.max_abs_x_after_10s_m < 0.25
    assert all(len(r.t_s) == 2400 for r in runs)

    class Dead:
        name = "zero"

        def env_kwargs(self):
            return {"actuation": "current", "observation": "measured"}

        def start(self, n):
            pass

        def predict(self, obs):
            return np.zeros((len(obs), 1), np.float32)

    dead, runs = ev.evaluate_actor(Dead(), p)
    assert dead.successes == 0 and dead.rms_theta_rad is None and dead.max_abs_x_after_10s_m is None
    assert all(r.terminated and len(r.t_s) < 2400 for r in runs)
    table = ev.markdown([dead, lqr], p)
    assert "| zero | current | measured | 0/7 |" in table and "fell" in table


# -- the policy bundle
def _tiny_ppo(env_kwargs=None, normalize=False):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from cartpend.sb3 import make_vec_env

    venv = make_vec_env("cartpend/Balance-v0", n_envs=2, seed=0, **(env_kwargs or {}))
    vn = VecNormalize(venv) if normalize else None
    model = PPO("MlpPolicy", vn or venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    return model, vn


def test_bundle_round_trip_applies_the_saved_normalization(tmp_path):
    model, vn = _tiny_ppo(normalize=True)
    path = policy_mod.save(model, tmp_path / "m.zip", {"algo": "ppo", "actuation": "current"}, vn)
    pol = policy_mod.load(path)
    assert pol.normalizer is not None and pol.meta["vecnormalize"] == "m.vecnormalize.pkl"
    obs = np.random.default_rng(0).uniform(-0.3, 0.3, (50, 4)).astype(np.float32)
    expected, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    assert np.allclose(pol.predict(obs), expected)
    raw, _ = model.predict(obs, deterministic=True)
    assert not np.allclose(pol.predict(obs), raw)  # it is not fed raw observations


def test_a_zip_without_its_model_json_or_vecnormalize_file_is_refused_by_load_eval_deploy_and_export(tmp_path, capsys):
    """Issue 34: a zip without MODEL.json was run as observation "measured" with no normalization,
    although trained on normalized estimates, and drove the cart past the soft limit. Every way in
    refuses it, naming the missing file and the MODEL.json that says what it was trained on."""
    from cartpend.cli import main as cli_main

    model, vn = _tiny_ppo(normalize=True)
    path = policy_mod.save(model, tmp_path / "m.zip", {"algo": "ppo", "actuation": "current"}, vn)
    meta = json.loads(path.with_suffix(".json").read_text())
    path.with_suffix(".json").unlink()
    missing = r"m\.json is missing beside it.*\"vecnormalize\": \"m\.vecnormalize\.pkl\""
    with pytest.raises(ValueError, match=missing):
        policy_mod.load(path)
    with pytest.raises(ValueError, match=missing):
        policy_mod.export_policy(path, tmp_path / "out.json")
    for argv in (["eval", str(path), "--starts", "1", "--seconds", "0.1"],
                 ["deploy", "--policy", str(path), "--rig", "udp://127.0.0.1:9", "--seconds", "0.1", "--log", str(tmp_path / "r.log")],
                 ["deploy", "--python-policy", "--policy", str(path), "--rig", "udp://127.0.0.1:9", "--seconds", "0.1",
                  "--log", str(tmp_path / "r.log")]):
        assert cli_main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "m.json is missing beside it" in err and "vecnormalize" in err, (argv, err)
    assert not (tmp_path / "r.log").exists() and not (tmp_path / "out.json").exists()
    # MODEL.json that does not say whether it was normalized, or names statistics that are not there
    path.with_suffix(".json").write_text(json.dumps({k: v for k, v in meta.items() if k != "vecnormalize"}))
    with pytest.raises(ValueError, match=r'"vecnormalize" is missing.*or null if it was trained without'):
        policy_mod.load(path)
    (tmp_path / "m.vecnormalize.pkl").unlink()
    path.with_suffix(".json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"m\.vecnormalize\.pkl does not exist"):
        policy_mod.read_meta(path)
    # saying it was trained without statistics is allowed
    path.with_suffix(".json").write_text(json.dumps({**meta, "vecnormalize": None}))
    assert policy_mod.load(path).normalizer is None


def test_bundle_mismatches_are_clear_errors(tmp_path):
    model, vn = _tiny_ppo(normalize=True)
    path = policy_mod.save(model, tmp_path / "m.zip", {"algo": "ppo"}, vn)
    meta = json.loads(path.with_suffix(".json").read_text())
    # statistics of another observation width
    from stable_baselines3.common.vec_env import VecNormalize

    from cartpend.sb3 import make_vec_env

    vn6 = VecNormalize(make_vec_env("cartpend/Track-v0", n_envs=1, seed=0))
    vn6.save(str(tmp_path / "six.pkl"))
    path.with_suffix(".json").write_text(json.dumps({**meta, "vecnormalize": "six.pkl"}))
    with pytest.raises(ValueError, match="statistics for 6 observation entries"):
        policy_mod.load(path)
    path.with_suffix(".json").write_text(json.dumps({**meta, "vecnormalize": "missing.pkl"}))
    with pytest.raises(ValueError, match="missing.pkl does not exist"):
        policy_mod.load(path)
    path.with_suffix(".json").write_text(json.dumps({**meta, "algo": "dqn"}))
    with pytest.raises(ValueError, match="algo must be one of"):
        policy_mod.load(path)
    path.with_suffix(".json").write_text(json.dumps({**meta, "colour": 1}))
    with pytest.raises(ValueError, match="unknown key 'colour'"):
        policy_mod.load(path)
    path.with_suffix(".json").write_text(json.dumps({**meta, "vecnormalize": None}))
    pol = policy_mod.load(path)
    import gymnasium as gym

    track = gym.make("cartpend/Track-v0")
    with pytest.raises(ValueError, match=r"trained on observations of shape \(4,\)"):
        pol.check_env(track.observation_space, track.action_space)
    phys = gym.make("cartpend/Balance-v0", action_units="physical")
    with pytest.raises(ValueError, match="action_units or actuation differ"):
        pol.check_env(phys.observation_space, phys.action_space)


# -- cartpend train: a short run proves the wiring (not the target)
def test_short_training_run_lengthens_episodes_and_writes_the_bundle(tmp_path):
    """100 k steps (about 30 s on this machine, 60 s with both cores busy) at a constant lr 3e-4.

    Why so many: at 40 k steps the mean episode length moved by 0.94-1.29x over four seeds,
    which is noise, not learning. At 100 k the mean of the last 50 episodes was 2.9-3.8x that
    of the first 50 on seeds 0-3, so 1.5x fails only if learning is broken."""
    from cartpend.recipes import load
    from cartpend.training import TrainSpec, train

    # the classic recipe (16 envs x 512 steps, 10 epochs), on which the figures above were measured
    recipe = load("ppo", "balance", [("n_timesteps", 100_000), ("n_envs", 8), ("n_steps", 256),
                                     ("batch_size", 256), ("learning_rate", 3e-4), ("eval.every_steps", 50_000),
                                     ("eval.starts", 2), ("eval.seconds", 5.0)], name="classic")
    spec = TrainSpec(recipe=recipe, out=tmp_path / "p.zip", progress=False, final_starts=2, final_seconds=5.0)
    result = train(spec)
    meta = json.loads((tmp_path / "p.json").read_text())
    hist = meta["metrics"]["eval_history"]
    assert [h["steps"] for h in hist] == [50_000, 100_000]
    assert (tmp_path / "p.vecnormalize.pkl").exists() and (tmp_path / "p.best.zip").exists()
    assert meta["hyperparams"]["n_timesteps"] == 100_000 and meta["metrics"]["protocol"]["runs"] == 3
    assert set(result.rows) == {"final", "best", "lqr"} and result.rows["lqr"].successes == 3
    # mean episode length over training rose: the first 50 episodes against the last 50
    lengths = result.episode_lengths
    assert len(lengths) > 300
    first, last = np.mean(lengths[:50]), np.mean(lengths[-50:])
    assert last > 1.5 * first, (first, last)


def test_a_tqc_recipe_trains_and_writes_a_bundle_that_loads_as_tqc(tmp_path):
    """The wiring only: tqc.yml's keys reach sb3-contrib's TQC (its quantile critics, gSDE) and the
    bundle loads back as TQC, exportable like SAC. 1500 steps learn nothing, and are not asked to."""
    from sb3_contrib import TQC

    from cartpend.recipes import load
    from cartpend.training import TrainSpec, train

    recipe = load("tqc", "balance", [("n_timesteps", 1500), ("learning_starts", 500), ("batch_size", 64),
                                     ("eval.every_steps", 1000), ("eval.starts", 1), ("eval.seconds", 1.0)],
                  actuation="voltage")
    spec = TrainSpec(recipe=recipe, actuation="voltage", out=tmp_path / "t.zip", progress=False, final_starts=1,
                     final_seconds=1.0)
    train(spec)
    pol = policy_mod.load(tmp_path / "t.zip")
    assert pol.meta["algo"] == "tqc" and isinstance(pol.model, TQC)
    assert pol.model.top_quantiles_to_drop_per_net == 2 and pol.model.policy.critic.n_quantiles == 25
    assert pol.model.use_sde and pol.actuation == "voltage"


def test_cli_eval_prints_the_policy_and_the_lqr(tmp_path, capsys):
    model, vn = _tiny_ppo(normalize=True)
    path = policy_mod.save(model, tmp_path / "m.zip", {"algo": "ppo", "actuation": "current"}, vn)
    out = tmp_path / "e.json"
    assert cli_main(["eval", str(path), "--starts", "2", "--seconds", "2", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "ppo:m" in text and "lqr-current-deadzone" in text
    rows = json.loads(out.read_text())["rows"]
    assert rows[1]["successes"] == 3 and rows[0]["runs"] == 3


@pytest.mark.parametrize("argv, match", [
    (["eval", "lqr", "--starts", "0"], "--starts"),
    (["eval", "lqr", "--seconds", "nan"], "--seconds"),
    (["eval", "nope.zip"], "no such file"),
    (["train", "--steps", "0"], "--steps"),
    (["train", "--eval-seconds", "inf"], "--eval-seconds"),
    (["train", "--threads", "0"], "--threads"),
])
def test_cli_bad_values_are_named(argv, match, capsys):
    assert cli_main(argv) == 2
    assert match in capsys.readouterr().err


def test_a_profile_with_its_own_draws_trains_on_them_and_is_evaluated_on_its_rig(tmp_path, monkeypatch):
    """`--randomize --profile X.toml` trains on X's [randomize] draws, but the selection and final
    evaluations (and the LQR beside them) run on X's own values: the published figures are the
    protocol on a rig, not on a spread of rigs."""
    from cartpend import evaluate as ev
    from cartpend._config import load_profile
    from cartpend.recipes import load
    from cartpend.training import TrainSpec, pinned_profile, train, train_env_kwargs

    prof = load_profile("report-rig")
    prof.set_randomize("rig.cart_mass_kg", 1.0, 1.6)
    prof.set_randomize_scale("rail_friction", 0.5, 1.5, ["effects.coulomb.coulomb_n", "effects.stiction.breakaway_n"])
    path = tmp_path / "rand.toml"
    path.write_text(prof.to_toml())
    pinned = pinned_profile(str(path))
    assert pinned.randomize() == [("rig.cart_mass_kg", prof.get("rig.cart_mass_kg"), prof.get("rig.cart_mass_kg"))]
    assert [g[1:3] for g in pinned.randomize_scales()] == [(1.0, 1.0)]

    recipe = load("ppo", "balance", [("n_timesteps", 512), ("n_envs", 1), ("n_steps", 512), ("batch_size", 64),
                                     ("eval.every_steps", 512), ("eval.starts", 1), ("eval.seconds", 1.0)],
                  randomized=True)
    spec = TrainSpec(recipe=recipe, profile=str(path), randomize=True, out=tmp_path / "p.zip", progress=False,
                     final_starts=1, final_seconds=1.0)
    assert train_env_kwargs(spec)["profile"].randomize()[0][1:] == (1.0, 1.6)  # training draws
    seen = []
    real = ev.evaluate_actor

    def spy(actor, protocol, profile=None, extra_kwargs=None):
        seen.append(profile)
        return real(actor, protocol, profile=profile, extra_kwargs=extra_kwargs)

    monkeypatch.setattr(ev, "evaluate_actor", spy)
    train(spec)
    assert len(seen) >= 4  # the selection run, final, best, the LQR
    for p in seen:
        assert all(lo == hi for _path, lo, hi in p.randomize()) and all(lo == hi == 1.0 for _n, lo, hi, _p in p.randomize_scales())
