"""The benchmark presets where one-step greedy planning is myopic (issue 8): the receding-horizon planner beats
the greedy one there, on paired seeds, through the evaluation harness's episode runner."""

from __future__ import annotations

import commaware
import numpy as np
import pytest

from baselines.runner import Chunk, run_chunk

SEEDS = (10000, 10001, 10002, 10003)


def mean_trace_p(preset: str, policy: str, steps: int) -> np.ndarray:
    chunk = Chunk("commaware/TargetTracking-v0", policy, SEEDS, scenario=preset, overrides={"max_episode_steps": steps})
    return np.array([r.mean_trace_p for r in run_chunk(chunk)])


def test_the_hard_presets_are_tracking_scenarios_with_their_reasons():
    wall = commaware.Scenario("tracking_wall").to_dict()
    assert wall["task"] == "target_tracking"
    assert wall["obstacles"] == [(9.0, 33.5, 21.0, 34.5)] or list(map(tuple, wall["obstacles"])) == [
        (9.0, 33.5, 21.0, 34.5)
    ]
    # The straight line from the start to the target crosses the wall.
    (x0, y0), (x1, y1) = wall["robot_start"], wall["target_x0"]
    x_at_wall = x0 + (x1 - x0) * (34.0 - y0) / (y1 - y0)
    assert 9.0 < x_at_wall < 21.0
    orbit = commaware.Scenario("tracking_orbit").to_dict()
    a = np.array(orbit["target_a"]).reshape(2, 2)
    np.testing.assert_allclose(a @ a.T, np.eye(2), atol=1e-15)  # a rotation
    speed = np.linalg.norm(a @ np.array(orbit["target_x0"]) - np.array(orbit["target_x0"]))
    assert speed > orbit["u_max"]  # the target outruns the robot


# Margins from the 100-seed evaluation in the README (wall: 0.12 vs 0.53 m^2; orbit: about 20 % lower).
@pytest.mark.parametrize(("preset", "steps", "ratio"), [("tracking_wall", 60, 0.5), ("tracking_orbit", 100, 0.9)])
def test_the_receding_horizon_planner_beats_greedy_where_myopia_is_the_problem(preset, steps, ratio):
    greedy = mean_trace_p(preset, "greedy_tgt", steps)
    lookahead = mean_trace_p(preset, "nonmyopic", steps)
    assert lookahead.mean() < ratio * greedy.mean(), (lookahead, greedy)
    assert (lookahead < greedy).sum() >= 3, (lookahead, greedy)
