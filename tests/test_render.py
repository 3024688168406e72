"""rgb_array frames drawn with numpy."""

import gymnasium as gym
import numpy as np

from conftest import make_vec


def test_frames_show_the_state(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    f0 = env.render()
    assert f0.dtype == np.uint8 and f0.ndim == 3 and f0.shape[2] == 3
    for _ in range(40):
        env.step(np.ones(1, np.float32))
    f1 = env.render()
    assert f1.shape == f0.shape and not np.array_equal(f0, f1)


def test_frame_content():
    env = gym.make("cartpend/Balance-v0", render_mode="rgb_array", initial_state=([0, 0, 0, 0], [0, 0, 0, 0]),
                   kicks=[], observation="state")
    env.reset(seed=0)
    frame = env.render()
    h, w, _ = frame.shape
    red = (frame[..., 0] > 200) & (frame[..., 1] < 80) & (frame[..., 2] < 80)
    cols = np.flatnonzero(red.any(axis=0))
    assert cols.min() < w / 2 < cols.max()  # soft-limit marks on both sides
    pole = (frame[..., 0] == 202) & (frame[..., 1] == 152)
    assert pole[: h // 2, w // 2 - 5 : w // 2 + 5].sum() > 100  # upright pendulum above the centre
    for _ in range(3):
        env.step(np.ones(1, np.float32))
    bar = env.render()[12:26]
    green = (bar[..., 1] > 150) & (bar[..., 0] < 80)
    assert np.flatnonzero(green.any(axis=0)).min() >= w // 2  # full positive command: bar to the right


def test_record_video_style_collection_and_vector_render():
    env = gym.make("cartpend/SwingUp-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frames = []
    for _ in range(5):
        env.step(env.action_space.sample())
        frames.append(env.render())
    assert len({f.tobytes() for f in frames}) > 1
    v = make_vec("cartpend/Track-v0", 3, render_mode="rgb_array")
    v.reset(seed=0)
    assert v.render().shape == frames[0].shape


def test_human_mode_draws_a_window():
    import warnings

    import matplotlib.pyplot as plt

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("cartpend/Balance-v0", render_mode="human")
        env.reset(seed=0)
        env.step(np.zeros(1, np.float32))
        fig = env.unwrapped._view._renderer._window[0]
        assert plt.fignum_exists(fig.number)
        env.close()
        assert not plt.fignum_exists(fig.number)


def test_record_video_writes_an_episode(tmp_path):
    from gymnasium.wrappers import RecordVideo

    tmp_path = tmp_path / "videos"

    env = RecordVideo(gym.make("cartpend/Balance-v0", render_mode="rgb_array", max_episode_steps=30),
                      str(tmp_path), episode_trigger=lambda i: True, disable_logger=True)
    env.reset(seed=0)
    for _ in range(30):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            break
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
