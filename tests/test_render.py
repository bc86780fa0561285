"""The renderer (commaware.render): frame size and type, what a frame shows, the per-episode rebuild,
the colour scales, ``human`` mode, the native vector env and a real ``RecordVideo`` episode.

(tests/test_envs.py checks the basics: one rgb_array frame, a human draw, a 4-step RecordVideo.)
No timings here: ``python benchmarks/bench_render.py`` measures the speed.
"""

from __future__ import annotations

import commaware  # noqa: F401  (registers the ids)
import gymnasium as gym
import numpy as np
import pytest
from commaware import render
from commaware.render import Renderer

from tests.test_envs import SMALL

OBSTACLES = [(2.0, 2.0, 5.0, 5.0), (15.0, 3.0, 18.0, 6.0)]
RIGHT = np.array([1.0, 0.0], dtype=np.float32)


def tracking(**kw) -> gym.Env:
    return gym.make("commaware/TargetTracking-v0", render_mode="rgb_array", obstacles=OBSTACLES, **{**SMALL, **kw})


def crop(frame: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
    r0, r1, c0, c1 = box
    return frame[r0:r1, c0:c1]


def pixel(box: tuple[int, int, int, int], x: float, y: float, ws=(0.0, 20.0)) -> tuple[int, int]:
    """The frame (row, col) of workspace point (x, y) in a panel (SMALL's square workspace)."""
    r0, r1, c0, c1 = box
    u, v = (x - ws[0]) / (ws[1] - ws[0]), (y - ws[0]) / (ws[1] - ws[0])
    return int(r0 + (1.0 - v) * (r1 - r0)), int(c0 + u * (c1 - c0))


def test_frames_are_uint8_rgb_of_one_size_across_steps_and_resets():
    env = tracking()
    shapes = set()
    for seed in (0, 1):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        for _ in range(6):
            frame = env.render()
            assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
            assert frame.flags.owndata  # a copy: the next draw does not change it
            shapes.add(frame.shape)
            env.step(env.action_space.sample())
    assert shapes == {(round(render.FIGSIZE_IN[1] * render.DPI), round(render.FIGSIZE_IN[0] * render.DPI), 3)}
    env.close()


def test_a_frame_keeps_its_pixels_after_later_draws():
    env = tracking()
    env.reset(seed=0)
    first = env.render()
    kept = first.copy()
    for _ in range(3):
        env.step(RIGHT)
        env.render()
    np.testing.assert_array_equal(first, kept)


def test_the_frame_changes_when_the_robot_moves_in_every_panel():
    env = tracking(robot_start=(8.0, 12.0))
    env.reset(seed=0)
    before = env.render()
    boxes = env.unwrapped._renderer.panel_boxes()
    env.step(RIGHT)
    after = env.render()
    assert after.shape == before.shape
    for box in boxes:  # the truth panel too: only its overlays changed, drawn over the saved background
        assert not np.array_equal(crop(before, box), crop(after, box))
    # ... and nothing changes when nothing happened: the same state draws the same frame.
    np.testing.assert_array_equal(env.render(), after)


def test_the_trajectory_and_the_robot_are_drawn():
    # ChannelLearning: no target marker or ellipse that could cover the path.
    env = gym.make(
        "commaware/ChannelLearning-v0", render_mode="rgb_array", robot_start=(4.0, 10.0), **{**SMALL, "u_max": 1.0}
    )
    env.reset(seed=0)
    start = env.render()
    boxes = env.unwrapped._renderer.panel_boxes()
    for _ in range(10):
        env.step(RIGHT)
    frame = env.render()
    end = env.unwrapped.render_state()["trajectory"][-1]
    np.testing.assert_allclose(end, (14.0, 10.0))

    def near(img, box, x, y, test):
        row, col = pixel(box, x, y)
        patch = img[row - 2 : row + 3, col - 2 : col + 3].astype(int)
        return bool(np.any(test(patch[..., 0], patch[..., 1], patch[..., 2])))

    def cyan(r, g, b):
        return (r < 80) & (g > 150) & (b > 150)

    def red(r, g, b):
        return (r > 200) & (g < 60) & (b < 60)

    def white(r, g, b):
        return (r > 200) & (g > 200) & (b > 200)

    for i in (2, 3):  # the path is cyan over the std and probability maps (neither colour map has cyan)
        assert near(frame, boxes[i], 9.0, 10.0, cyan) and not near(start, boxes[i], 9.0, 10.0, cyan)
    for i in (0, 1):  # ... and white over the SNR maps (viridis has no white)
        assert near(frame, boxes[i], 9.0, 10.0, white) and not near(start, boxes[i], 9.0, 10.0, white)
    for box in boxes:  # the robot: a red dot at its position
        assert near(frame, box, 14.0, 10.0, red) and not near(start, box, 14.0, 10.0, red)
    env.close()


def test_a_reset_rebuilds_the_static_parts():
    env = tracking()
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(5):
        env.step(env.action_space.sample())
    last = env.render()
    truth_box = env.unwrapped._renderer.panel_boxes()[0]
    env.reset(seed=1)
    frame = env.render()
    # The truth panel shows the new episode's truth: most of its pixels changed.
    changed = np.any(crop(frame, truth_box) != crop(last, truth_box), axis=-1)
    assert changed.mean() > 0.5
    # The reused renderer draws exactly what a new one draws (truth, contour, colour scales, layout).
    np.testing.assert_array_equal(frame, Renderer("rgb_array", 10).draw(env.unwrapped.render_state()))
    env.close()


def test_an_episode_with_the_same_truth_is_still_a_new_episode():
    truth = np.random.default_rng(0).normal(-50.0, 8.0, (40, 40))
    env = tracking(truth_snr_db=truth)
    env.reset(seed=0)
    first = env.render()
    for _ in range(4):
        env.step(RIGHT)
        env.render()
    env.reset(seed=0)  # same truth, same start: t went back to 0
    np.testing.assert_array_equal(env.render(), first)


def test_colour_scales_only_widen_and_hold_the_data():
    lim = render._widen(None, -83.2, -41.7)
    assert lim[0] <= -83.2 and -41.7 <= lim[1] and lim[1] - lim[0] < 1.5 * (83.2 - 41.7)
    assert render._widen(lim, -80.0, -45.0) == lim  # narrower data: unchanged
    wider = render._widen(lim, -90.0, -45.0)
    assert wider[0] <= -90.0 and wider[1] >= lim[1]
    assert render._widen(None, 0.3, 1.7, zero_floor=True)[0] == 0.0
    lo, hi = render._widen(None, 2.0, 2.0)
    assert lo < 2.0 < hi  # a constant map still gets a scale


def test_a_prediction_outside_the_colour_scale_widens_it_for_the_rest_of_the_episode():
    env = tracking()
    env.reset(seed=0)
    s = env.unwrapped.render_state()
    r = Renderer("rgb_array", 10)
    before = r.draw(s)
    r0, r1, _, c1 = r.panel_boxes()[1]
    bar = (slice(r0, r1), slice(c1, before.shape[1]))  # the predicted panel's colour bar and its ticks
    wider = r.draw({**s, "t": s["t"] + 1, "mean_db": s["mean_db"] + 60.0})
    assert not np.array_equal(wider[bar], before[bar])
    back = r.draw({**s, "t": s["t"] + 2})  # in range again: the scale stays (frames stay comparable)
    np.testing.assert_array_equal(back[bar], wider[bar])
    assert r._snr_lim[1] >= float(np.max(s["mean_db"])) + 60.0


def test_no_predicted_contour_when_the_threshold_is_out_of_range():
    env = tracking(threshold_db=20.0)  # above every SNR: no connected region, no contour line
    env.reset(seed=0)
    env.render()
    env.step(RIGHT)
    assert env.render().shape[2] == 3
    assert len(env.unwrapped._renderer._mean_contour.get_xdata()) == 0


def test_human_mode_across_a_reset():
    import matplotlib

    matplotlib.use("Agg")  # headless: the figure is drawn, no window opens
    env = gym.make("commaware/TargetTracking-v0", render_mode="human", obstacles=OBSTACLES, **SMALL)
    for seed in (0, 1):
        env.reset(seed=seed)  # human mode draws on reset and step
        env.step(RIGHT)
    renderer = env.unwrapped._renderer
    assert all(not im.get_animated() for im in renderer._images)  # a full draw shows every artist
    assert renderer._images[1].get_array().shape == (8, 8)
    env.close()


def test_native_vector_env_frames_across_autoreset():
    venv = gym.make_vec(
        "commaware/TargetTracking-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        render_mode="rgb_array",
        max_episode_steps=3,
        **SMALL,
    )
    venv.reset(seed=0)
    shapes = set()
    for _ in range(7):
        venv.step(venv.action_space.sample())
        frames = venv.render()
        shapes |= {f.shape for f in frames}
    assert len(shapes) == 1
    venv.close()


def test_record_video_of_two_episodes(tmp_path):
    pytest.importorskip("moviepy")
    folder = tmp_path / "videos"
    env = gym.make(
        "commaware/TargetTracking-v0", render_mode="rgb_array", max_episode_steps=10, obstacles=OBSTACLES, **SMALL
    )
    env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda e: True, disable_logger=True)
    env.action_space.seed(0)
    for seed in (0, 1):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            done = terminated or truncated
    env.close()
    videos = sorted(folder.glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4", "rl-video-episode-1.mp4"]
    assert all(v.stat().st_size > 0 for v in videos)
