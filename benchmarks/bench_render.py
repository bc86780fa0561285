"""Rendering speed: ``render_mode="rgb_array"`` frames and a recorded video.

``TargetTracking-v0`` with its defaults (50 m x 50 m, 100 x 100 truth cells, 32 x 32 belief maps),
random actions (seeded):

1. ``env.render()`` during a 200-step episode: median and 90th percentile per frame (the step
   excluded), and the first frame of an episode (``env.render()`` after ``reset``: the static parts,
   truth panel, colour bars, ticks, titles, are drawn again), median over a few resets.
2. A whole 200-step episode under ``gymnasium.wrappers.RecordVideo`` (reset, 200 steps, a frame
   each, and the mp4 encoding by moviepy at close): wall time.

Usage: ``python -m benchmarks.bench_render [--quick]`` (prints the section).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ENV_ID = "commaware/TargetTracking-v0"
STEPS = 200


def frame_times(steps: int, resets: int) -> dict[str, float]:
    import commaware  # noqa: F401  (registers the ids)
    import gymnasium as gym

    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    env.action_space.seed(0)
    t0 = time.perf_counter()
    frame = env.render()  # imports matplotlib, builds the first figure
    cold = time.perf_counter() - t0
    per_frame = []
    for _ in range(steps):
        env.step(env.action_space.sample())
        t0 = time.perf_counter()
        env.render()
        per_frame.append(time.perf_counter() - t0)
    first = []
    for seed in range(1, resets + 1):
        env.reset(seed=seed)
        t0 = time.perf_counter()
        env.render()
        first.append(time.perf_counter() - t0)
    env.close()
    return {
        "shape": frame.shape,
        "cold_ms": 1e3 * cold,
        "median_ms": 1e3 * float(np.median(per_frame)),
        "p90_ms": 1e3 * float(np.percentile(per_frame, 90)),
        "reset_ms": 1e3 * float(np.median(first)),
    }


def record_video_time(steps: int) -> dict[str, float]:
    import commaware  # noqa: F401
    import gymnasium as gym

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "videos"
        t0 = time.perf_counter()
        env = gym.make(ENV_ID, render_mode="rgb_array", max_episode_steps=steps)
        env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda e: True, disable_logger=True)
        env.reset(seed=0)
        env.action_space.seed(0)
        done = False
        n = 0
        while not done:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            done = terminated or truncated
            n += 1
        t_frames = time.perf_counter() - t0
        env.close()  # encodes the mp4
        wall = time.perf_counter() - t0
        (video,) = folder.glob("*.mp4")
        return {"steps": n, "wall_s": wall, "encode_s": wall - t_frames, "mb": video.stat().st_size / 1e6}


def run(quick: bool = False) -> str:
    steps = 50 if quick else STEPS
    f = frame_times(steps, 2 if quick else 5)
    v = record_video_time(steps)
    h, w, _ = f["shape"]
    return "\n".join(
        [
            "## Rendering (`bench_render`)\n",
            f"`{ENV_ID}` defaults (100 x 100 truth cells, 32 x 32 belief maps), random actions, "
            f'`render_mode="rgb_array"`: {w} x {h} RGB frames.\n',
            "| | ms |",
            "|---|---:|",
            f"| `env.render()` during a {steps}-step episode, median | {f['median_ms']:.1f} |",
            f"| same, 90th percentile | {f['p90_ms']:.1f} |",
            f"| first frame after `reset` (static parts redrawn), median | {f['reset_ms']:.1f} |",
            f"| first frame of the process (matplotlib imported) | {f['cold_ms']:.0f} |",
            "",
            f"A {v['steps']}-step episode under `gymnasium.wrappers.RecordVideo` (reset, steps, frames, mp4 "
            f"encoding at close): {v['wall_s']:.1f} s wall, of which {v['encode_s']:.1f} s encoding "
            f"({v['mb']:.2f} MB).",
        ]
    )


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv))
