"""The receding-horizon team planner (``Team.planner_actions(..., "trace_p", horizon=H)``) against a numpy oracle."""

from __future__ import annotations

import itertools

import commaware
import numpy as np
import pytest

SMALL = {"map_shape": 8, "x": (0.0, 20.0), "y": (0.0, 20.0), "base_station": (14.1, 14.1), "prior_fraction": 0.02}
# Five moves (stay + 4 headings of u_max = 1 m), no refinement; every packet received (p = 1).
TINY = {"planner_headings": 4, "planner_radii": 1, "planner_refine": False, "threshold_db": -200.0}
COS, SIN = np.cos(0.1), np.sin(0.1)
TARGET = {"target_a": (COS, -SIN, SIN, COS), "target_x0": (12.0, 12.0), "target_p0": (0.5, 0.1, 0.1, 0.2)}


def _noise_info(d: dict, q: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Lambda^-1(q, x): 1 / g(r) along q - x, 1 / (rho g(r)) across (Sec. III-B)."""
    v = q - x
    r = np.hypot(*v)
    u = v / r
    w = np.array([-u[1], u[0]])
    g = d["eta"] * (r - d["r_s"]) ** 2 + d["eps"]
    return np.outer(u, u) / g + np.outer(w, w) / (d["rho"] * g)


def _oracle(team: commaware.Team, sequential: bool) -> list[np.ndarray]:
    """Each robot's first move of its best 2-step path by enumeration: sum over h of -tr(J_h^-1), J_1 = J(t+1|t) +
    sum_j Lambda_j^-1, J_2 = (A J_1^-1 A^T + Theta)^-1 + sum_j Lambda_j^-1 (Eq. 16-18, p = 1), j over the earlier
    robots' chosen paths (sequential) and the robot itself."""
    d = team.to_dict()
    a = np.asarray(d["target_a"]).reshape(2, 2)
    theta = np.asarray(d["process_cov"]).reshape(2, 2)
    rs = team.render_state()
    p = np.asarray(rs["target_cov"])
    x1 = a @ np.asarray(rs["target_estimate"])
    xs = [x1, a @ x1]
    j_pred = np.linalg.inv(a @ p @ a.T + theta)
    moves = [np.zeros(2)] + [np.array([np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)]) for k in range(4)]
    chosen: list[list[np.ndarray]] = []
    firsts = []
    for q in team.positions():
        best, best_path = -np.inf, None
        for u1, u2 in itertools.product(moves, moves):
            path = [q + u1, q + u1 + u2]
            if not all(0 <= c <= 20 for pt in path for c in pt):  # the robots stay far from q_b here
                continue
            j, v = j_pred, 0.0
            for h in range(2):
                if h:
                    j = np.linalg.inv(a @ np.linalg.inv(j) @ a.T + theta)
                for other in chosen:
                    j = j + _noise_info(d, other[h], xs[h])
                j = j + _noise_info(d, path[h], xs[h])
                v -= np.trace(np.linalg.inv(j))
            if v > best + 1e-12:
                best, best_path = v, path
        assert best_path is not None
        firsts.append(best_path[0] - q)
        if sequential:
            chosen.append(best_path)
    return firsts


@pytest.mark.parametrize("planner", ["sequential", "independent"])
def test_two_step_team_plans_are_the_enumerated_best(planner):
    starts = [(7.0, 12.0), (7.0, 12.3)]
    team = commaware.Team("paper_tracking", n_robots=2, robot_starts=starts, **SMALL, **TINY, **TARGET)
    team.reset(1)
    rng = np.random.default_rng(0)
    differ = 0
    for t in range(12):
        want = _oracle(team, planner == "sequential")
        got = team.planner_actions(planner, "trace_p", horizon=2, beam_width=5)
        assert np.allclose(got, np.asarray(want), atol=1e-6), f"t={t}: {got} vs {want}"
        differ += not np.allclose(want, _oracle(team, planner != "sequential"), atol=1e-6)
        # Alternate the planner's moves with random ones, so the filter's covariance turns.
        team.step(got if t % 2 else rng.uniform(-0.3, 0.3, size=(2, 2)))
    assert differ > 0, "conditioning on the earlier robot's path changed no choice"


def test_horizon_one_is_the_greedy_team_planner_and_bad_settings_name_the_parameter():
    team = commaware.Team("team_tracking")
    team.reset(3)
    for _ in range(5):
        greedy = team.planner_actions("sequential", "trace_p")
        for b in (1, 4, 16):
            assert np.array_equal(team.planner_actions("sequential", "trace_p", horizon=1, beam_width=b), greedy)
        hz = team.planner_actions("sequential", "trace_p", horizon=4, beam_width=4)
        assert np.array_equal(hz, team.planner_actions("sequential", "trace_p", horizon=4, beam_width=4))
        team.step(hz)
    for kwargs, name in [({"horizon": 0}, "horizon"), ({"horizon": 65}, "horizon"), ({"beam_width": 0}, "beam_width")]:
        with pytest.raises(ValueError, match=name):
            team.planner_actions("sequential", "trace_p", **kwargs)
    with pytest.raises(ValueError, match="horizon"):
        team.planner_actions("sequential", "chnl", horizon=4)


def test_the_harness_parses_the_planner_options():
    from baselines import team as team_eval

    p = team_eval.make_team_policy("sequential:trace_p:horizon=8,beam_width=4", "team_tracking")
    assert (p.team, p.objective, p.options) == ("sequential", "trace_p", {"horizon": 8, "beam_width": 4})
    for spec, name in [
        ("sequential:trace_p:horizon=0", "horizon"),
        ("sequential:trace_p:beam_width=two", "beam_width"),
        ("sequential:trace_p:depth=3", "depth"),
        ("sequential:tot:gamma=x", "gamma"),
    ]:
        with pytest.raises(ValueError, match=name):
            team_eval.make_team_policy(spec, "team_tracking")
