"""The vector environment: equal to single environments, autoreset semantics, seeding."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from conftest import make_vec, random_actions

N = 8
SEED = 1000
STEPS = 400
# Short episodes so that every environment ends (and resets) several times.
KW = dict(episode_length_s=0.4)



def _steps(v) -> np.ndarray:
    """Control periods since each env's reset."""
    return np.array([v.unwrapped._batch.steps(i) for i in range(v.num_envs)])

def run_singles(env_id, actions, mode, **kw):
    """8 single environments seeded SEED + i, driven as the vector env's mode says."""
    envs = [gym.make(env_id, **KW, **kw) for _ in range(N)]
    first = np.stack([e.reset(seed=SEED + i)[0] for i, e in enumerate(envs)])
    pending = [False] * N
    out = []
    for a in actions:
        obs, rew, term, trunc, states, final = [], [], [], [], [], [None] * N
        for i, e in enumerate(envs):
            if mode == "next_step" and pending[i]:
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _ = e.step(a[i])
                if mode == "same_step" and (te or tr):
                    final[i] = o
                    o, _ = e.reset()
            pending[i] = te or tr
            obs.append(o), rew.append(r), term.append(te), trunc.append(tr), states.append(e.unwrapped.state)
        out.append((np.stack(obs), np.array(rew), np.array(term), np.array(trunc), np.stack(states), final))
    return first, out


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
@pytest.mark.parametrize("env_id", ["cartpend/Balance-v0", "cartpend/Track-v0", "cartpend/SwingUp-v0"])
def test_vector_equals_single_envs(env_id, mode):
    actions = random_actions(np.random.default_rng(7), N, STEPS)
    first, singles = run_singles(env_id, actions, mode)
    v = make_vec(env_id, N, autoreset_mode=mode, **KW)
    obs, _ = v.reset(seed=SEED)
    assert np.array_equal(obs, first)
    ends = 0
    for k, a in enumerate(actions):
        obs, rew, term, trunc, infos = v.step(a)
        s_obs, s_rew, s_term, s_trunc, s_states, s_final = singles[k]
        assert np.array_equal(obs, s_obs), k
        assert np.array_equal(v.unwrapped.states, s_states), k
        np.testing.assert_allclose(rew, s_rew, rtol=1e-12, atol=1e-15)
        assert np.array_equal(term, s_term) and np.array_equal(trunc, s_trunc), k
        done = term | trunc
        ends += int(done.sum())
        if mode == "same_step":
            if done.any():
                assert np.array_equal(infos["_final_obs"], done)
                for i in range(N):
                    if done[i]:
                        assert np.array_equal(infos["final_obs"][i], s_final[i])
                    else:
                        assert infos["final_obs"][i] is None
            else:
                assert "final_obs" not in infos
    assert ends >= N  # every environment ended at least once on average


def test_next_step_autoreset_semantics():
    v = make_vec("cartpend/Balance-v0", 3, max_episode_steps=5, kicks=[])
    assert v.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    v.reset(seed=0)
    a = np.zeros((3, 1), np.float32)
    for _ in range(4):
        _, _, term, trunc, _ = v.step(a)
        assert not trunc.any()
    last, rew, term, trunc, _ = v.step(a)
    assert trunc.all() and not term.any()
    # next step: reset, action ignored, reward 0, flags False, time back to 0
    obs, rew, term, trunc, infos = v.step(np.ones((3, 1), np.float32))
    assert np.all(rew == 0) and not term.any() and not trunc.any()
    assert not np.array_equal(obs, last)
    assert np.all(_steps(v) == 0)
    assert np.all(v.unwrapped.applied_commands == 0)
    # and the episode runs again
    obs2, rew2, *_ = v.step(a)
    assert np.all(_steps(v) == 1) and np.all(rew2 > 0)


def test_next_step_autoreset_ignores_the_action_of_a_resetting_env():
    v = make_vec("cartpend/Balance-v0", 3, max_episode_steps=2, kicks=[])
    v.reset(seed=0)
    a = np.zeros((3, 1), np.float32)
    v.step(a)
    _, _, _, trunc, _ = v.step(a)
    assert trunc.all()
    # Being reset, the envs ignore their actions, as gymnasium's autoreset does: even NaN.
    _, rew, *_ = v.step(np.full((3, 1), np.nan, np.float32))
    assert np.all(rew == 0)
    # Running again, a NaN action is an error that names the env.
    bad = np.zeros((3, 1), np.float32)
    bad[1] = np.nan
    with pytest.raises(ValueError, match=r"action\[1\]: must be a finite number"):
        v.step(bad)


def test_same_step_autoreset_semantics():
    v = make_vec("cartpend/Balance-v0", 3, max_episode_steps=5, kicks=[], autoreset_mode="same_step")
    v.reset(seed=0)
    a = np.zeros((3, 1), np.float32)
    for _ in range(4):
        _, _, _, trunc, infos = v.step(a)
        assert not trunc.any() and "final_obs" not in infos
    obs, rew, term, trunc, infos = v.step(a)
    assert trunc.all() and np.all(rew > 0)
    assert infos["_final_obs"].all() and infos["_final_info"].all()
    assert all(isinstance(o, np.ndarray) and o.shape == (4,) for o in infos["final_obs"])
    assert np.all(_steps(v) == 0)  # the returned obs is the reset one
    for i in range(3):
        assert not np.array_equal(infos["final_obs"][i], obs[i])
    _, rew, term, trunc, _ = v.step(a)
    assert np.all(_steps(v) == 1) and not trunc.any()


def test_terminated_env_resets_alone():
    """Only the environment that fell is reset (next-step)."""
    low = [0, 0, 0.0, 0.0]
    v = make_vec("cartpend/Balance-v0", 2, kicks=[], initial_state=(low, low), observation="state")
    v.reset(seed=0)
    v.unwrapped.kick(1, 5.0)  # environment 1 falls quickly
    a = np.zeros((2, 1), np.float32)
    for _ in range(200):
        _, _, term, _, _ = v.step(a)
        if term[1]:
            break
    assert term[1] and not term[0]
    steps0 = _steps(v)[0]
    obs, rew, term, trunc, _ = v.step(a)
    assert _steps(v)[1] == 0 and _steps(v)[0] == steps0 + 1
    assert rew[1] == 0 and rew[0] > 0


def test_per_env_seeds_and_seed_lists():
    v = make_vec("cartpend/Balance-v0", 4)
    obs, _ = v.reset(seed=10)
    single = [gym.make("cartpend/Balance-v0").reset(seed=10 + i)[0] for i in range(4)]
    assert np.array_equal(obs, np.stack(single))
    assert len({tuple(o) for o in obs}) == 4  # each environment its own stream
    obs2, _ = v.reset(seed=[13, 12, 11, 10])
    assert np.array_equal(obs2, np.stack(single[::-1]))
    with pytest.raises(ValueError, match="one per environment"):
        v.reset(seed=[1, 2])


def test_large_batch_runs_parallel_path():
    v = make_vec("cartpend/Balance-v0", 300)
    obs, _ = v.reset(seed=0)
    single = gym.make("cartpend/Balance-v0")
    s_obs, _ = single.reset(seed=299)
    a = np.full((300, 1), 0.1, np.float32)
    for _ in range(20):
        obs, *_ = v.step(a)
        s_obs, *_ = single.step(a[299])
    assert np.array_equal(obs[299], s_obs)
    assert np.all(np.isfinite(obs))


def test_gymnasium_vector_wrappers_work():
    import warnings

    from gymnasium.wrappers.vector import ClipAction, NormalizeObservation, RecordEpisodeStatistics

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = RecordEpisodeStatistics(NormalizeObservation(ClipAction(make_vec("cartpend/Balance-v0", 8, max_episode_steps=50))))
        v.reset(seed=0)
        for _ in range(50):
            _, _, _, _, info = v.step(v.action_space.sample())
        assert info["_episode"].all() and np.all(info["episode"]["l"] == 50)
        sync = gym.make_vec("cartpend/Balance-v0", num_envs=3, vectorization_mode="sync")
        assert np.array_equal(sync.reset(seed=5)[0], make_vec("cartpend/Balance-v0", 3).reset(seed=5)[0])
