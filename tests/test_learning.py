"""Issue 33: the fast recipes' pieces, reproducible training, and rows as statistics over seeds.

The recipes' targets (a Balance policy in a minute, >= 95 % protocol success,
stable at 1x/2x/4x steps, five seeds a row) are measured by
benches/rl_baselines.py, not here: a test must not depend on how fast the
machine is. Here: the adaptive rate's rule, recipe names, that a training is
bit for bit the same for a seed (and not for another), what MODEL.json
records, the time breakdown's structure, and the seed sweep on local Ray.
"""

from __future__ import annotations

import json
import math
import re
import socket
import subprocess
import sys

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from cartpend import recipes, sweep, sweep_report
from cartpend.adaptive_rate import AdaptiveRate
from cartpend.training import Stopwatch, TrainSpec, train


# -- the adaptive learning rate
def test_the_adaptive_rate_follows_the_kl_within_its_bounds():
    r = AdaptiveRate(rate=1e-3, desired_kl=0.01, factor=1.5, min_rate=1e-4, max_rate=2e-3)
    r.update(0.05)  # over twice the desired KL: down
    assert r.rate == pytest.approx(1e-3 / 1.5)
    r.update(0.01)  # within [K/2, 2K]: held
    assert r.rate == pytest.approx(1e-3 / 1.5)
    for _ in range(10):
        r.update(0.001)  # under half: up, to the cap
    assert r.rate == 2e-3
    for _ in range(50):
        r.update(1.0)
    assert r.rate == 1e-4
    r.update(float("nan"))
    r.update(None)
    assert r.rate == 1e-4 and r(0.3) == 1e-4  # SB3 calls it as a schedule


@pytest.mark.parametrize("spec, match", [
    ({"adaptive": 1e-3, "desired": 0.01}, r"learning_rate\.desired: unknown key"),
    ({"adaptive": float("nan")}, r"learning_rate\.adaptive \(starting rate\): must be a number"),
    ({"adaptive": 1e-3, "desired_kl": -1}, r"learning_rate\.desired_kl"),
    ({"adaptive": 1e-3, "max_rate": float("inf")}, r"learning_rate\.max_rate"),
    ({"desired_kl": 0.01}, "needs 'adaptive: STARTING_RATE'"),
    ({"adaptive": 0.5, "max_rate": 0.1}, r"must lie in \[min_rate, max_rate\]"),
])
def test_bad_adaptive_rates_are_named(spec, match):
    with pytest.raises(ValueError, match=match):
        recipes.load("ppo", "balance", [("learning_rate", spec)])


def test_an_adaptive_rate_is_for_ppo_only():
    with pytest.raises(ValueError, match="adaptive rate follows the KL of PPO's updates; sac"):
        recipes.load("sac", "balance", [("learning_rate", {"adaptive": 1e-3})])


# -- recipe names
def test_the_default_recipes_are_the_fast_ones_and_the_classic_ones_are_kept():
    """Balance's default is the fast recipe (many envs, an adaptive rate, early stopping), the classic
    one kept under `classic`; so is Track's (64 envs, early stopping on the tracking error, the
    selection's best as the final model; @fast is its old name), the 16-env recipe kept as @classic;
    SwingUp's default is its classic recipe with early stopping (its fast recipe, @fast, does not
    catch yet)."""
    fast = recipes.load("ppo", "balance")
    classic = recipes.load("ppo", "balance", name="classic")
    assert fast.name == "default" and classic.name == "classic"
    assert fast.n_envs >= 16 * classic.n_envs and fast.stagger_starts and not classic.stagger_starts
    assert isinstance(fast.algo_kwargs["learning_rate"], AdaptiveRate) and fast.eval["stop_after"] == 3
    assert classic.algo_kwargs["learning_rate"](0.5) == pytest.approx(0.5 * classic.algo_kwargs["learning_rate"](1.0))
    assert recipes.load("ppo", "track").record == recipes.load("ppo", "track", name="fast").record
    track_fast, track_classic = recipes.load("ppo", "track"), recipes.load("ppo", "track", name="classic")
    assert track_fast.n_envs == 64 and isinstance(track_fast.algo_kwargs["learning_rate"], AdaptiveRate)
    assert track_classic.n_envs == 16 and track_classic.eval["stop_after"] == 0
    # Track's streak also asks for the tracking error (it balances long before it follows)
    assert track_fast.eval["stop_after"] == 3 and track_fast.eval["stop_figure_max"] == pytest.approx(0.03)
    assert track_fast.eval["final"] == "best" and track_classic.eval["final"] == "last"
    assert track_fast.eval["stop_patience"] == 4 and track_classic.eval["stop_patience"] == 0
    swing, swing_classic = recipes.load("ppo", "swingup").record, recipes.load("ppo", "swingup", name="classic").record
    assert swing["eval"]["stop_after"] == 3 and swing_classic["eval"]["stop_after"] == 0
    assert {k: v for k, v in swing.items() if k != "eval"} == {k: v for k, v in swing_classic.items() if k != "eval"}
    assert recipes.load("ppo", "swingup", name="fast").n_envs == 256
    assert recipes.names("ppo", "balance") == ["default", "classic"]
    assert recipes.names("ppo", "track") == ["default", "classic", "fast"]


def test_an_unknown_recipe_name_lists_the_tasks_recipes(capsys):
    from cartpend.cli import main as cli_main

    with pytest.raises(ValueError, match=r"no recipe 'fastest' for balance; it has: default, classic"):
        recipes.load("ppo", "balance", name="fastest")
    assert cli_main(["train", "--recipe", "fastest"]) == 2
    assert "recipe: ppo.yml has no recipe 'fastest'" in capsys.readouterr().err


# -- reproducible training
def _tiny(seed: int, out, threads: int = 2):
    recipe = recipes.load("ppo", "balance", [("n_timesteps", 4096), ("n_envs", 64), ("n_steps", 16),
                                             ("batch_size", 256), ("n_epochs", 2), ("eval.every_steps", 2048),
                                             ("eval.starts", 1), ("eval.seconds", 1.0)])
    return train(TrainSpec(recipe=recipe, seed=seed, out=out, threads=threads, progress=False, final_starts=1,
                           final_seconds=1.0))


def _params(path):
    return PPO.load(str(path), device="cpu").policy.state_dict()


def test_the_same_seed_trains_the_same_model_bit_for_bit(tmp_path):
    _tiny(3, tmp_path / "a" / "p.zip")
    _tiny(3, tmp_path / "b" / "p.zip")
    _tiny(4, tmp_path / "c" / "p.zip")
    a, b, c = (_params(tmp_path / d / "p.zip") for d in "abc")
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert any(not torch.equal(a[k], c[k]) for k in a)  # another seed: another model
    ma, mb = (json.loads((tmp_path / d / "p.json").read_text()) for d in "ab")
    assert ma["metrics"]["eval_history"] == mb["metrics"]["eval_history"]
    # the adaptive rate moved during training and is recorded with each evaluation
    rates = [h["learning_rate"] for h in ma["metrics"]["eval_history"]]
    assert len(rates) == 2 and all(0 < r <= 1e-3 for r in rates)


def test_the_provenance_is_the_code_that_started_the_training(tmp_path, monkeypatch):
    """A checkout that moves on while a training runs (a sweep beside a commit) must not relabel the
    model: MODEL.json and the best checkpoint's hold what was read when the training started."""
    from cartpend import provenance

    calls = []

    def record():
        calls.append(len(calls))
        return {"commit": f"{len(calls):040x}", "dirty": False, "threads": {"torch_intra_op": 1}}

    monkeypatch.setattr(provenance, "record", record)
    _tiny(0, tmp_path / "p.zip", threads=1)
    assert calls == [0]
    for name in ("p.json", "p.best.json"):
        assert json.loads((tmp_path / name).read_text())["provenance"]["commit"] == f"{1:040x}", name


def test_model_json_records_versions_commit_threads_and_where_the_time_went(tmp_path):
    result = _tiny(0, tmp_path / "p.zip", threads=1)
    meta = json.loads((tmp_path / "p.json").read_text())
    prov = meta["provenance"]
    assert prov["versions"]["torch"] == torch.__version__.split("+")[0] or prov["versions"]["torch"] == torch.__version__
    assert prov["versions"]["stable_baselines3"] and prov["versions"]["gymnasium"] and prov["cartpend"]
    assert prov["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", prov["commit"])
    assert prov["threads"]["torch_intra_op"] == 1
    assert meta["hyperparams"]["recipe"] == "default"
    t = meta["metrics"]["time_s"]
    assert set(Stopwatch.KEYS) | {"rollout_other", "wall"} <= set(t)
    assert all(t[k] >= 0 for k in Stopwatch.KEYS)
    # the parts nest: env, forward passes and evaluations are inside the rollout, and rollout and
    # updates inside the wall time (rounding to 0.01 s aside)
    assert t["env"] + t["policy"] + t["evaluation"] <= t["rollout"] + 0.03
    assert t["rollout"] + t["update"] <= t["wall"] + 0.02
    assert t["env"] > 0 and t["update"] > 0 and t["evaluation"] > 0
    assert result.time_s == t and meta["metrics"]["steps_per_s"] > 0


# -- rows as statistics
def test_the_interval_over_seeds_is_rliables_iqm_with_a_bootstrap_interval():
    values = [1.0, 0.9, 0.95, 0.2, 1.0, 1.0, 0.85, 0.9]
    cell = sweep.interval_over_seeds(values)
    x = np.sort(values)
    assert cell["iqm"] == pytest.approx(np.mean(x[2:6]))  # the middle half of 8
    lo, hi = cell["ci95"]
    assert lo <= cell["iqm"] <= hi and hi - lo > 0 and cell["n"] == 8
    # seeds that balanced no run have no figure: left out and counted
    assert sweep.interval_over_seeds([None, 0.02, 0.03, float("nan")])["n"] == 2
    assert sweep.interval_over_seeds([None])["iqm"] is None


@pytest.mark.parametrize("field, value, match", [
    ("seeds", 0, r"seeds: the number of training seeds must be an int in \[1, 1000\], got 0"),
    ("rows", ["balance-current-dqn"], "rows: unknown row 'balance-current-dqn'"),
    ("backend", "slurm", "backend: must be one of local, ray"),
])
def test_bad_sweeps_are_named(field, value, match, tmp_path):
    spec = sweep.SweepSpec(rows=["balance-current-ppo"], out=tmp_path)
    setattr(spec, field, value)
    with pytest.raises(ValueError, match=match):
        sweep.run(spec)


def test_a_ray_address_that_does_not_answer_is_a_clear_error(capsys):
    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ValueError, match=rf"ray_address: nothing answers at 127.0.0.1:{port}"):
        sweep.check_ray_address(f"127.0.0.1:{port}", timeout_s=2.0)
    with pytest.raises(ValueError, match="expected HOST:PORT"):
        sweep.check_ray_address("not-an-address")
    from cartpend.cli import main as cli_main

    assert cli_main(["sweep", "--backend", "ray", "--ray-address", f"127.0.0.1:{port}", "--seeds", "1"]) == 2
    assert "nothing answers" in capsys.readouterr().err
    assert cli_main(["sweep", "--seeds", "0"]) == 2
    assert "seeds: the number of training seeds" in capsys.readouterr().err


TINY = ["n_timesteps=2048", "n_envs=32", "n_steps=16", "batch_size=128", "n_epochs=1", "eval.every_steps=2048",
        "eval.starts=1", "eval.seconds=0.5"]


def test_a_seed_sweep_on_a_local_ray_with_two_workers_gathers_one_table(tmp_path):
    """Three seeds of a tiny recipe as Ray tasks on two local workers: every bundle comes back into
    the sweep folder, and the table, results and profiles are written from them."""
    spec = sweep.SweepSpec(rows=["balance-current-ppo"], seeds=3, out=tmp_path / "sw", backend="ray", workers=2,
                           overrides=TINY, train_extra=["--eval-starts", "2", "--eval-seconds", "1.0"],
                           progress=False)
    results = sweep.run(spec)
    row = results["rows"]["balance-current-ppo"]
    assert row["failed_seeds"] == [], row["errors"]
    assert row["seeds"] == [0, 1, 2]
    assert row["runs"] == 3 * 3  # 2 random starts + the report's, per seed
    for seed in range(3):
        meta = json.loads((tmp_path / "sw" / "balance-current-ppo" / f"seed-{seed}" / "policy.json").read_text())
        assert meta["seed"] == seed and meta["provenance"]["threads"]["torch_intra_op"] == 1
        assert f"--seed {seed}" in meta["command"] and str(tmp_path / "sw") in meta["command"]
    # the designed controller ran the seeds' own protocol (2 starts + the report's), not the published 21
    assert row["peer"]["controller"] == "lqr-current-deadzone" and row["peer"]["runs"] == 3
    table = (tmp_path / "sw" / "table.md").read_text()
    assert "| balance-current-ppo | 3 |" in table and "--backend ray" in table
    assert (tmp_path / "sw" / "profiles.png").stat().st_size > 10_000, (tmp_path / "sw" / "profiles.png").stat()
    assert json.loads((tmp_path / "sw" / "results.json").read_text())["rows"]["balance-current-ppo"]["seeds"] == [0, 1, 2]
    # --report-only: the same table from the bundles, training nothing; a fourth seed has no bundle
    again = sweep.run(sweep.SweepSpec(rows=["balance-current-ppo"], seeds=4, out=tmp_path / "sw", train=False,
                                      progress=False))["rows"]["balance-current-ppo"]
    assert again["per_seed"] == row["per_seed"] and again["peer"] == row["peer"]
    assert again["failed_seeds"] == [3] and "no bundle at" in again["errors"][0]
    assert not (tmp_path / "sw" / "balance-current-ppo" / "seed-3").exists()


def test_the_table_marks_rows_where_every_seed_fell():
    r = {"row": "x", "task": "balance", "randomize": False, "seeds": [0], "failed_seeds": [], "successes": 0,
         "runs": 21, "ci95": [0.0, 0.15], "success_iqm": {"iqm": 0.0, "ci95": [0.0, 0.0]},
         "figure_iqm": {"iqm": None, "ci95": None}, "worst_seed": {"seed": 0, "successes": 0, "runs": 21, "figure": None},
         "peer": None, "per_seed": [], "wall_s": [10.0]}
    line = sweep_report._row_line(r)
    assert "| fell |" in line and "seed 0: 0/21, fell" in line and "none built" in line


# -- envs out of lockstep
def test_reset_mask_resets_only_the_envs_it_names():
    import gymnasium as gym

    import cartpend  # noqa: F401  (registers the envs)

    v = gym.make_vec("cartpend/SwingUp-v0", num_envs=3, vectorization_mode="vector_entry_point")
    v.reset(seed=5)
    for _ in range(40):
        obs, *_ = v.step(np.full((3, 1), 0.3, dtype=np.float32))
    before = obs.copy()
    obs, _ = v.reset(options={"reset_mask": np.array([False, True, False])})
    b = v.unwrapped._batch
    assert [b.time_s(i) for i in range(3)] == [pytest.approx(0.2), 0.0, pytest.approx(0.2)]
    assert np.array_equal(obs[[0, 2]], before[[0, 2]]) and not np.array_equal(obs[1], before[1])
    with pytest.raises(ValueError, match=r"options.reset_mask: must be a bool array of num_envs \(3\)"):
        v.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match="seed: not with options.reset_mask"):
        v.reset(seed=1, options={"reset_mask": np.ones(3, dtype=bool)})
    with pytest.raises(ValueError, match="only 'reset_mask' is supported"):
        v.reset(options={"mask": 1})


def test_staggered_starts_spread_the_first_episodes_over_the_episode_length():
    """SwingUp from hanging with no command never terminates: without staggering every env would
    reach the time limit at the same step. With it, env i's first episode ends at its drawn step
    (a truncation, with the terminal observation), and every later one a full episode after."""
    from cartpend.sb3 import make_vec_env
    from cartpend.training import StaggeredStarts

    n, length = 16, 40
    v = StaggeredStarts(make_vec_env("cartpend/SwingUp-v0", n_envs=n, seed=0, max_episode_steps=length), seed=3)
    v.reset()
    cuts = v._cut.copy()
    ends = {i: [] for i in range(n)}
    for t in range(1, 2 * length + 1):
        _obs, _r, dones, infos = v.step(np.zeros((n, 1), dtype=np.float32))
        for i in np.flatnonzero(dones):
            assert infos[i]["TimeLimit.truncated"] and infos[i]["terminal_observation"].shape == (v.observation_space.shape[0],)
            ends[i].append(t)
    assert len(set(cuts.tolist())) >= 8 and cuts.min() >= 1 and cuts.max() <= length  # spread out
    for i in range(n):
        assert ends[i][0] == cuts[i], (i, ends[i], cuts[i])
        assert all(b - a == length for a, b in zip(ends[i], ends[i][1:])), ends[i]


def test_a_number_without_a_dot_is_read_as_a_number():
    """YAML 1.1 reads `3e-4` as text, which SB3 then refused with an AssertionError."""
    assert recipes.parse_override("learning_rate=3e-4") == ("learning_rate", 3e-4)
    assert recipes.parse_override("learning_rate=lin_3e-4") == ("learning_rate", "lin_3e-4")
    r = recipes.load("sac", "balance", [recipes.parse_override("learning_rate=3e-4")])
    assert r.algo_kwargs["learning_rate"] == 3e-4


def test_each_training_of_a_sweep_is_one_cartpend_train_command_with_its_rows_overrides(tmp_path):
    spec = sweep.SweepSpec(rows=["balance-current-ppo", "balance-voltage-sac"], seeds=2, first_seed=3, out=tmp_path,
                           overrides=["eval.starts=2"], row_overrides={"balance-voltage-sac": ["n_timesteps=600000"]})
    spec.check()
    jobs = spec.jobs()
    assert [(j.row, j.seed) for j in jobs] == [("balance-current-ppo", 3), ("balance-current-ppo", 4),
                                               ("balance-voltage-sac", 3), ("balance-voltage-sac", 4)]
    argv = sweep.train_argv(spec, jobs[2], tmp_path / "p.zip", threads=2)
    assert argv[:9] == ["train", "--task", "balance", "--actuation", "voltage", "--algo", "sac", "--seed", "3"]
    assert argv[argv.index("--threads") + 1] == "2"
    assert [argv[i + 1] for i, a in enumerate(argv) if a == "--set"] == ["eval.starts=2", "n_timesteps=600000"]
    assert "--set" in sweep.train_argv(spec, jobs[0], tmp_path / "p.zip", 1)
    assert "n_timesteps=600000" not in sweep.train_argv(spec, jobs[0], tmp_path / "p.zip", 1)
    with pytest.raises(ValueError, match="row_overrides: 'track-current-ppo' is not one of the sweep's rows"):
        sweep.SweepSpec(rows=["balance-current-ppo"], row_overrides={"track-current-ppo": []}).check()


def _selection_scores(history: list[dict]) -> list[tuple]:
    """The selection's score of each evaluation, written out apart from training._score: success
    first, then rms theta (Balance's figure), then time upright; higher is better."""
    return [(h["successes"] / h["runs"], -h["rms_theta_rad"] if h["rms_theta_rad"] is not None else -math.inf,
             h["mean_time_upright_s"]) for h in history]


def test_final_best_makes_the_selection_best_the_final_bundle(tmp_path):
    """`eval.final: best`: MODEL.zip is the selection's best checkpoint (its own network and
    statistics), MODEL.json says so and keeps the steps trained; the default keeps the last model."""
    base = [("n_timesteps", 8192), ("n_envs", 32), ("n_steps", 16), ("batch_size", 128), ("n_epochs", 1),
            ("eval.every_steps", 2048), ("eval.starts", 2), ("eval.seconds", 0.5)]
    for final in ("best", "last"):
        recipe = recipes.load("ppo", "balance", [*base, ("eval.final", final)])
        train(TrainSpec(recipe=recipe, seed=0, out=tmp_path / final / "p.zip", threads=1, progress=False,
                        final_starts=1, final_seconds=0.5))
    best = json.loads((tmp_path / "best" / "p.json").read_text())
    last = json.loads((tmp_path / "last" / "p.json").read_text())
    history = best["metrics"]["eval_history"]
    assert [h["steps"] for h in history] == [h["steps"] for h in last["metrics"]["eval_history"]]
    scores = _selection_scores(history)
    picked = history[max(range(len(scores)), key=lambda i: (scores[i], -i))]["steps"]
    assert best["steps"] == picked and best["metrics"]["final"] == "best"
    assert best["metrics"]["trained_steps"] == last["steps"] >= 8192
    assert ((tmp_path / "best" / "p.vecnormalize.pkl").read_bytes()
            == (tmp_path / "best" / "p.best.vecnormalize.pkl").read_bytes())
    assert "final" not in last["metrics"]

    def weights(path):
        return [t.detach().numpy() for t in PPO.load(str(path), device="cpu").policy.state_dict().values()]

    def same(a, b):
        return all(np.array_equal(x, y) for x, y in zip(weights(a), weights(b), strict=True))

    assert same(tmp_path / "best" / "p.zip", tmp_path / "best" / "p.best.zip")
    # the two trainings are the same run (one seed): its last network differs from its best unless the last was best
    assert same(tmp_path / "last" / "p.zip", tmp_path / "best" / "p.zip") == (last["steps"] == picked)
    with pytest.raises(ValueError, match=r"eval.final: must be one of last, best"):
        recipes.load("ppo", "balance", [("eval.final", "first")])


def test_early_stopping_ends_training_after_enough_perfect_selection_evaluations(tmp_path):
    """Selection runs of 0.05 s cannot fall: every evaluation balances every start, so with
    stop_after 2 the training ends at its second evaluation, far inside its budget, and the model of
    that moment is the final one; with stop_after 0 it runs the whole budget."""
    base = [("n_timesteps", 40_960), ("n_envs", 64), ("n_steps", 16), ("batch_size", 256), ("n_epochs", 1),
            ("eval.every_steps", 2048), ("eval.starts", 2), ("eval.seconds", 0.05)]
    # stop_figure_max 1e-9: every start balanced, but no rms theta is that small, so no streak forms
    for stop_after, figure_max, out in ((2, None, "stop"), (0, None, "full"), (2, 1e-9, "strict")):
        recipe = recipes.load("ppo", "balance", [*base, ("eval.stop_after", stop_after),
                                                  ("eval.stop_figure_max", figure_max)])
        train(TrainSpec(recipe=recipe, seed=0, out=tmp_path / out / "p.zip", threads=1, progress=False,
                        final_starts=1, final_seconds=0.5))
    stop = json.loads((tmp_path / "stop" / "p.json").read_text())
    full = json.loads((tmp_path / "full" / "p.json").read_text())
    strict = json.loads((tmp_path / "strict" / "p.json").read_text())
    assert strict["steps"] == 40_960 and strict["metrics"]["stopped_early_at"] is None
    assert all(h["successes"] == h["runs"] for h in strict["metrics"]["eval_history"])
    assert [h["successes"] == h["runs"] for h in stop["metrics"]["eval_history"]] == [True, True]
    assert stop["steps"] == stop["metrics"]["stopped_early_at"] == 2048 * 2
    assert full["steps"] == 40_960 and full["metrics"]["stopped_early_at"] is None
    for meta in (stop, full):  # the time breakdown nests whether the training ran out or stopped in a rollout
        t = meta["metrics"]["time_s"]
        assert t["env"] + t["policy"] + t["evaluation"] <= t["rollout"] + 0.03, t
    assert len(full["metrics"]["eval_history"]) == 20
    with pytest.raises(ValueError, match=r"eval.stop_after: must be an int in \[0, 1000\]"):
        recipes.load("ppo", "balance", [("eval.stop_after", -1)])
    for bad in (0, -0.1, float("nan"), float("inf"), "0.03", True):
        with pytest.raises(ValueError, match=r"eval.stop_figure_max: must be a number in \(0, 10\]"):
            recipes.load("ppo", "balance", [("eval.stop_figure_max", bad)])


def test_patience_ends_training_once_evaluations_bring_no_new_best(tmp_path):
    """`eval.stop_patience`: the training ends at the first evaluation that is the patience'th in a
    row without a new best, and its final model is that best. The run without patience is the
    same training (one seed) for longer: its history says where the patient one must stop."""
    base = [("n_timesteps", 40_960), ("n_envs", 64), ("n_steps", 16), ("batch_size", 256), ("n_epochs", 1),
            ("eval.every_steps", 2048), ("eval.starts", 2), ("eval.seconds", 0.05), ("eval.final", "best"),
            ("eval.stop_after", 0)]
    for patience, out in ((1, "patient"), (0, "full")):
        recipe = recipes.load("ppo", "balance", [*base, ("eval.stop_patience", patience)])
        train(TrainSpec(recipe=recipe, seed=0, out=tmp_path / out / "p.zip", threads=1, progress=False,
                        final_starts=1, final_seconds=0.5))
    patient = json.loads((tmp_path / "patient" / "p.json").read_text())
    full = json.loads((tmp_path / "full" / "p.json").read_text())
    history = full["metrics"]["eval_history"]
    scores = _selection_scores(history)
    best_i, stop_i = 0, None
    for i in range(1, len(scores)):
        if scores[i] > scores[best_i]:
            best_i = i
        else:  # patience 1: the first evaluation without a new best ends the training
            stop_i = i
            break
    assert stop_i is not None, "the full run improved at every evaluation: the test needs a non-improving one"
    assert patient["metrics"]["stopped_early_at"] == history[stop_i]["steps"] < 40_960
    assert [h["steps"] for h in patient["metrics"]["eval_history"]] == [h["steps"] for h in history[:stop_i + 1]]
    assert patient["steps"] == history[best_i]["steps"] and patient["metrics"]["final"] == "best"
    assert full["metrics"]["stopped_early_at"] is None
    with pytest.raises(ValueError, match=r"eval.stop_patience: 4 needs eval.final: best"):
        recipes.load("ppo", "balance", [("eval.stop_patience", 4), ("eval.final", "last")])
    for bad in (-1, 1.5, True, float("nan")):
        with pytest.raises(ValueError, match=r"eval.stop_patience: must be an int in \[0, 1000\]"):
            recipes.load("ppo", "balance", [("eval.stop_patience", bad), ("eval.final", "best")])


def test_figure_profiles_compare_each_seed_with_the_designed_controller_in_the_same_runs(tmp_path):
    """The right panel of the profiles: each seed's figure over the peer's (a seed that balanced no
    run is never within any tau), drawn for rows whose seeds all succeed (where the success profile
    cannot tell them apart)."""
    from cartpend import sweep_report

    def seed(i, figure):
        return {"seed": i, "successes": 21, "runs": 21, "figure": figure}

    row = {"task": "track", "per_seed": [seed(0, 0.03), seed(1, 0.06), seed(2, None)],
           "peer": {"track_rms_m": 0.03, "rms_theta_rad": 0.5}}
    assert sweep_report.figure_ratios(row).ravel().tolist() == [1.0, 2.0, math.inf]
    assert sweep_report.figure_ratios({**row, "peer": None}) is None
    assert sweep_report.figure_ratios({**row, "peer": {"track_rms_m": float("nan")}}) is None
    balance = {**row, "task": "balance", "peer": {"rms_theta_rad": 0.015}}
    assert sweep_report.figure_ratios(balance).ravel()[1] == pytest.approx(4.0)
    out = sweep_report.plot_profiles({"rows": {"track-current-ppo": row}}, tmp_path / "p.png")
    assert out is not None and out.stat().st_size > 10_000
