"""stable-baselines3 over the Rust batch: VecEnv contract and a short PPO run."""

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

import cartpend.sb3


def test_vec_env_contract():
    venv = cartpend.sb3.make_vec_env("cartpend/Balance-v0", n_envs=4, seed=3, max_episode_steps=5, kicks=[])
    assert isinstance(venv, VecEnv) and venv.num_envs == 4
    obs = venv.reset()
    assert obs.shape == (4, 4) and obs.dtype == np.float32
    import gymnasium as gym

    first = np.stack([gym.make("cartpend/Balance-v0", kicks=[]).reset(seed=3 + i)[0] for i in range(4)])
    assert np.array_equal(obs, first)
    a = np.zeros((4, 1), np.float32)
    for _ in range(4):
        obs, rew, dones, infos = venv.step(a)
        assert not dones.any() and all(i == {} for i in infos)
    obs, rew, dones, infos = venv.step(a)
    assert dones.all() and rew.dtype == np.float32
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["episode"]["l"] == 5 and 0 < info["episode"]["r"] <= 5
        term = info["terminal_observation"]
        assert term.shape == (4,) and not np.array_equal(term, obs[i])
    assert venv.get_attr("num_envs") == [4] * 4
    with pytest.raises(ValueError, match="env_id: must be one of"):
        cartpend.sb3.make_vec_env("CartPole-v1")


def test_ppo_trains_saves_loads_predicts(tmp_path):
    venv = cartpend.sb3.make_vec_env("cartpend/Balance-v0", n_envs=8, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, n_epochs=2, seed=0, device="cpu", verbose=0)
    model.learn(total_timesteps=2048)
    assert model.num_timesteps >= 2048
    assert len(model.ep_info_buffer) > 0  # episode statistics reach SB3's logger
    path = tmp_path / "ppo_balance"
    model.save(path)
    loaded = PPO.load(path, env=venv, device="cpu")
    obs = venv.reset()
    actions, _ = loaded.predict(obs, deterministic=True)
    expected, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (8, 1)
    np.testing.assert_allclose(actions, expected)
    assert np.all(np.abs(actions) <= 1.0 + 1e-6)
    obs, rew, dones, infos = venv.step(actions)
    assert np.all(np.isfinite(obs)) and np.all((rew >= 0) & (rew <= 1))
