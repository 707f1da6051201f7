"""Gymnasium rendering: ``render_mode="rgb_array"`` on every id and on the vector environment,
the picture a function of the task's state, Gymnasium's checker with its render checks, a video
written by ``RecordVideo``, and Stable-Baselines3's way of asking for a render mode."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import RecordVideo

import readerlab

ALL_IDS = list(readerlab.ENV_IDS)


def _frame(id, seed, steps=0, **keys):
    env = gymnasium.make(id, render_mode="rgb_array", **keys)
    env.reset(seed=seed)
    action = np.where(np.arange(env.action_space.shape[0]) % 2 == 0, 1.0, -0.5).astype(np.float32)
    for _ in range(steps):
        env.step(action)
    return env.render()


@pytest.mark.parametrize("id", ALL_IDS)
def test_rgb_array_is_the_tasks_picture(id):
    width, height = readerlab.RENDER_SIZE
    first = _frame(id, 3)
    assert first.shape == (height, width, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 2, "a picture, not a blank"
    np.testing.assert_array_equal(first, _frame(id, 3), err_msg="same seed, same picture")
    assert not np.array_equal(first, _frame(id, 3, steps=10)), "ten steps changed nothing"
    small = _frame(id, 3, render_size=(48, 32))
    assert small.shape == (32, 48, 3)


@pytest.mark.parametrize("id", ALL_IDS)
def test_metadata_and_the_checker(id, recwarn):
    env = gymnasium.make(id, render_mode="rgb_array")
    assert env.metadata["render_modes"] == ["rgb_array"]
    assert isinstance(env.metadata["render_fps"], int) and env.metadata["render_fps"] >= 1
    assert env.render_mode == "rgb_array"
    check_env(env.unwrapped)
    assert [str(w.message) for w in recwarn] == []


def test_rendering_is_asked_for_or_refused_clearly(recwarn):
    env = gymnasium.make("readerlab/SequentialReach-v0")
    env.reset(seed=0)
    assert env.render() is None
    assert any("without a render mode" in str(w.message) for w in recwarn)
    # Unknown modes are a TypeError: what Stable-Baselines3's make_vec_env (which asks for
    # "rgb_array" first and falls back without a mode) and Gymnasium's own envs use.
    with pytest.raises(TypeError, match="render_mode must be None or 'rgb_array'"):
        readerlab.ReaderlabEnv("sequential-reach", render_mode="ansi")
    with pytest.raises(TypeError):
        readerlab.make_vec("SequentialReach-v0", num_envs=2, render_mode="human")
    for size in [(0, 10), (10, 9000), "big", (1, 2, 3)]:
        with pytest.raises(ValueError, match="render_size"):
            gymnasium.make("readerlab/SequentialReach-v0", render_mode="rgb_array", render_size=size)


def test_a_render_leaves_the_episode_alone():
    drawn = gymnasium.make("readerlab/SequentialTouch-v0", render_mode="rgb_array")
    plain = gymnasium.make("readerlab/SequentialTouch-v0")
    a, _ = drawn.reset(seed=11)
    b, _ = plain.reset(seed=11)
    action = np.full(6, 0.3, dtype=np.float32)
    for _ in range(8):
        drawn.render()
        a = drawn.step(action)[0]
        b = plain.step(action)[0]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("id", ALL_IDS)
def test_the_vector_env_renders_every_sub_environment(id):
    env = readerlab.make_vec(id, num_envs=3, render_mode="rgb_array", render_size=(60, 40))
    env.reset(seed=5)  # sub-environment i gets seed 5 + i
    frames = env.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    for i, frame in enumerate(frames):
        np.testing.assert_array_equal(frame, _frame(id, 5 + i, render_size=(60, 40)))
    assert env.metadata["render_modes"] == ["rgb_array"]


def test_record_video_writes_a_video(tmp_path):
    env = gymnasium.make("readerlab/POMountainCarContinuous-v0", render_mode="rgb_array", time_limit=30)
    env = RecordVideo(env, video_folder=str(tmp_path / "videos"), episode_trigger=lambda episode: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.array([1.0], dtype=np.float32))
        done = terminated or truncated
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000, videos
