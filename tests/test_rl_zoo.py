"""Issue 35, item 7: rl-zoo3 trains on the registered env from the project's recipe file.

`python -m cartpend.zoo` writes the recipe `cartpend train` uses as an rl-zoo3 `-conf`
file; `python -m rl_zoo3.train` then trains a few thousand steps on `cartpend/Balance-v0`
(`--gym-packages cartpend` registers it) and saves a model that acts on the env.
"""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import yaml

import cartpend  # noqa: F401  (registers the envs)
from cartpend import recipes, zoo


def test_the_zoo_file_is_the_recipe_cartpend_train_uses():
    d = zoo.hyperparams("ppo", "balance")["cartpend/Balance-v0"]
    own = recipes.raw("ppo", "balance")
    for k in ("n_envs", "n_timesteps", "normalize", "policy", "n_steps", "batch_size", "gamma", "gae_lambda", "policy_kwargs"):
        assert d[k] == own[k], k
    assert d["learning_rate"] == own["learning_rate"]["adaptive"]  # the KL-adaptive rate's start
    assert d["env_kwargs"] == {**own["env_kwargs"], "actuation": "current"}
    assert not set(d) & set(zoo.LEFT_OUT)
    # The voltage drive's values come in with it.
    v = zoo.hyperparams("sac", "balance", actuation="voltage")["cartpend/Balance-v0"]
    assert v["env_kwargs"]["actuation"] == "voltage"
    want = recipes.for_actuation("sac", "balance", recipes.raw("sac", "balance"), "voltage")
    assert v["learning_rate"] == want["learning_rate"] and v["env_kwargs"] == {**want["env_kwargs"], "actuation": "voltage"}


def test_bad_task_and_missing_directory_are_named(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="task: allowed balance"):
        zoo.hyperparams("ppo", "juggle")
    with pytest.raises(ValueError, match="does not exist"):
        zoo.write(tmp_path / "no" / "zoo.yml", "ppo", "balance")


def test_rl_zoo3_trains_a_few_thousand_steps_on_balance_from_the_recipe(tmp_path):
    conf = tmp_path / "zoo.yml"
    assert zoo.main(["ppo", "balance", str(conf)]) == 0
    logs = tmp_path / "logs"
    # The recipe's own values, fewer envs and a shorter rollout: 2 rollouts of 2048 steps.
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "cartpend/Balance-v0", "--gym-packages", "cartpend",
           "-conf", str(conf), "-n", "4096", "--seed", "0", "--eval-freq", "-1", "-f", str(logs), "--vec-env", "dummy",
           "--hyperparams", "n_envs:4", "n_steps:512", "batch_size:512", "n_epochs:2"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, cwd=tmp_path)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    models = [m for m in logs.rglob("*.zip")]
    assert models, list(logs.rglob("*"))
    run = models[0].parent
    # rl-zoo3 saved the hyperparameters it trained with: the recipe's.
    configs = list(run.rglob("config.yml"))
    assert configs, list(run.rglob("*"))
    saved = dict(yaml.unsafe_load(configs[0].read_text()))
    assert saved["gamma"] == 0.995 and saved["n_envs"] == 4 and saved["env_kwargs"]["observation"] == "estimate"
    # The model acts on the registered env (the estimate observation's space).
    from stable_baselines3 import PPO

    model = PPO.load(models[0], device="cpu")
    env = gym.make("cartpend/Balance-v0", **saved["env_kwargs"])
    obs, _ = env.reset(seed=0)
    assert model.observation_space.shape == env.observation_space.shape
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1,) and np.all(np.isfinite(action))
