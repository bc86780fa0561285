"""The decision time of the team planners (``commaware._core.Team.planner_actions``: every robot's action).

One episode per preset (``team_tracking``, ``team_split``; ``Team.reset(10000)``), driven by the sequential
greedy ``trace_p`` planner; at every step each planner below decides on the same state (interleaved, so every
planner meets the same beliefs), and the table gives the median over the steps (on a loaded machine the upper
percentiles are the scheduler's). One process, one thread (``RAYON_NUM_THREADS=1``), through the bare binding.
"""

from __future__ import annotations

import os
import time

import numpy as np
from commaware import _core

#: (label, team, objective, horizon, beam width).
PLANNERS = (
    ("independent tgt (greedy)", "independent", "tgt", 1, 16),
    ("sequential trace_p (greedy)", "sequential", "trace_p", 1, 16),
    ("sequential trace_p H = 4, B = 4", "sequential", "trace_p", 4, 4),
    ("sequential trace_p H = 8, B = 16", "sequential", "trace_p", 8, 16),
    ("sequential trace_p H = 12, B = 16", "sequential", "trace_p", 12, 16),
)


def measure(preset: str, quick: bool) -> dict[str, np.ndarray]:
    """Per planner, its decision times [s] over the steps of one episode."""
    team = _core.Team(preset, max_episode_steps=40 if quick else 200)
    team.reset(10_000)
    times: dict[str, list[float]] = {p[0]: [] for p in PLANNERS}
    while team.t < team.to_dict()["max_episode_steps"]:
        for label, kind, objective, horizon, beam in PLANNERS:
            t0 = time.perf_counter()
            team.planner_actions(kind, objective, horizon=horizon, beam_width=beam)
            times[label].append(time.perf_counter() - t0)
        team.step(team.planner_actions("sequential", "trace_p"))
    return {k: np.asarray(v) for k, v in times.items()}


def run(quick: bool = False) -> str:
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    lines = ["## Team planners' decision time (`bench_team_planners`)", "", __doc__.split("\n\n", 1)[1].strip(), ""]
    for preset in ("team_tracking", "team_split"):
        t = measure(preset, quick)
        ref = np.median(t[PLANNERS[1][0]])
        lines += [
            f"`{preset}` ({len(t[PLANNERS[0][0]])} decisions):",
            "",
            "| planner | median [ms] | median / sequential greedy |",
            "|---|---:|---:|",
        ]
        for label, v in t.items():
            lines.append(f"| {label} | {1e3 * np.median(v):.2f} | {np.median(v) / ref:.2f} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
