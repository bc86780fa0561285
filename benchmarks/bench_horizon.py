"""The receding-horizon (non-myopic) planner: decision time against the greedy planner, in the environment.

``TargetTracking-v0`` (default ``paper_tracking`` and ``tracking_wall``): 200-step episodes driven by the planner
itself (objective ``tgt``), seeds 10000.., the time of each ``planner_action`` call (the Python call included),
median and 90th percentile over every decision, with k growing from 100 to ~300 along the episode. The greedy
planner (horizon 1) evaluates 65 candidates plus up to 64 refinement probes; the beam search
``n_candidates + B (H - 1) (n_headings + 1)`` step values.

Usage: ``python -m benchmarks.bench_horizon [--quick]`` (prints the section).
"""

from __future__ import annotations

import sys
import time

import numpy as np

CONFIGS = [(1, 1), (6, 8), (12, 16), (20, 32)]


def decision_times(scenario: str, horizon: int, beam: int, episodes: int) -> np.ndarray:
    import commaware  # noqa: F401
    import gymnasium as gym

    env = gym.make("commaware/TargetTracking-v0", scenario=scenario)
    times = []
    for seed in range(10000, 10000 + episodes):
        env.reset(seed=seed)
        for _ in range(200):
            t0 = time.perf_counter()
            action = env.unwrapped.planner_action("tgt", horizon=horizon, beam_width=beam)
            times.append(time.perf_counter() - t0)
            env.step(action)
    return np.array(times) * 1e3


def run(quick: bool) -> str:
    episodes = 1 if quick else 5
    lines = [
        "## Receding-horizon planner (`bench_horizon`)\n",
        f'`planner_action("tgt", horizon=H, beam_width=B)` in `TargetTracking-v0`, {episodes} planner-driven '
        "200-step episodes per row (k = 100 -> ~300 measurements), ms per decision including the Python call. "
        "H = 1 is the greedy planner (with its refinement). Default of the `nonmyopic` baseline: H = 12, B = 16.\n",
        "| scenario | H | B | median [ms] | p90 [ms] | vs greedy (median) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for scenario in ("paper_tracking", "tracking_wall"):
        base = None
        for h, b in CONFIGS:
            t = decision_times(scenario, h, b, episodes)
            med = float(np.median(t))
            base = base or med
            lines.append(f"| {scenario} | {h} | {b} | {med:.2f} | {np.percentile(t, 90):.2f} | {med / base:.1f}x |")
    lines.append("\nReproduce: `python -m benchmarks.run --only horizon`.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv))
