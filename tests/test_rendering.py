"""rgb_array rendering (TinyRenderer, headless): chase and top-down views, RecordVideo."""

import gymnasium as gym
import numpy as np
import pytest

import sh_gym  # noqa: F401


@pytest.mark.parametrize("camera", ["chase", "top_down"])
def test_rgb_array_frames(camera):
    env = gym.make("ShGym/NarrowGap-v1", render_mode="rgb_array", camera=camera)
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
        assert frame.std() > 5  # an image with content, not a blank frame
        env.step(np.array([1.0, 0, 0, 0], np.float32))
        env.step(np.array([1.0, 0, 0, 0], np.float32))
        assert not np.array_equal(env.render(), frame) or camera == "top_down"
    finally:
        env.close()


def test_views_differ_and_no_render_mode_returns_none():
    frames = {}
    for camera in ("chase", "top_down"):
        env = gym.make(
            "ShGym/NarrowGap-v1", render_mode="rgb_array", camera=camera, render_size=(96, 64)
        )
        env.reset(seed=0)
        frames[camera] = env.render()
        env.close()
    assert frames["chase"].shape == (64, 96, 3)
    assert np.abs(frames["chase"].astype(int) - frames["top_down"]).mean() > 5
    env = gym.make("ShGym/NarrowGap-v1")
    env.reset(seed=0)
    assert env.render() is None
    env.close()


@pytest.mark.filterwarnings("ignore:.*render_mode='ansi'")
def test_bad_render_arguments_raise():
    with pytest.raises(ValueError):
        gym.make("ShGym/NarrowGap-v1", render_mode="ansi").unwrapped  # noqa: B018
    with pytest.raises(ValueError):
        gym.make("ShGym/NarrowGap-v1", camera="fisheye")


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = gym.make("ShGym/NarrowGap-v1", render_mode="rgb_array", render_size=(96, 64))
    folder = tmp_path / "videos"
    env = RecordVideo(env, str(folder), episode_trigger=lambda i: True, disable_logger=True)
    try:
        env.reset(seed=0)
        for _ in range(5):
            env.step(np.array([0.5, 0, 0, 0], np.float32))
    finally:
        env.close()
    videos = list(folder.glob("*.mp4"))
    assert videos and videos[0].stat().st_size > 0


def test_plot_episode_writes_a_png(tmp_path):
    from sh_gym.plotting import plot_episode

    env = gym.make("ShGym/Dynamic-v1")
    obs, _ = env.reset(seed=0)
    path = [obs["state"][:3].copy()]
    for _ in range(10):
        obs, *_ = env.step(np.array([0.5, 0, 0, 0], np.float32))
        path.append(obs["state"][:3].copy())
    spec = env.unwrapped.spec_scenario
    env.close()
    out = tmp_path / "episode.png"
    fig = plot_episode(spec, np.array(path), out, end_time=1.0)
    assert len(fig.axes) == 2 and out.stat().st_size > 10_000
    top = fig.axes[0]
    # one patch per obstacle (moving ones twice: start and end pose), plus bounds, agent, goal
    assert len(top.patches) >= len(spec.obstacles) + 3


def test_goal_is_drawn_in_frames():
    """The top-down frame shows a green blob at the goal's pixel; without the marker the
    same pixel is not green."""
    env = gym.make(
        "ShGym/NarrowGap-v1", render_mode="rgb_array", camera="top_down", render_size=(320, 160)
    )
    try:
        env.reset(seed=0)
        world = env.unwrapped._world
        frame = env.render().astype(int)
        world.client.removeBody(world.goal_marker)
        bare = env.render().astype(int)
    finally:
        env.close()
    # green dominates where the marker was drawn, and only there did the frame change
    changed = np.abs(frame - bare).sum(axis=2) > 30
    assert changed.sum() > 20
    r, g, b = (frame[..., i][changed].mean() for i in range(3))
    assert g > r + 20 and g > b + 20


def test_human_mode_without_display_raises_before_connecting(monkeypatch):
    from sh_gym.sim.world import DisplayError

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(DisplayError, match="rgb_array"):
        gym.make("ShGym/NarrowGap-v1", render_mode="human")
    assert issubclass(DisplayError, RuntimeError)
