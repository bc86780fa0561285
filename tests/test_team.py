"""The team (``commaware._core.Team``) and its PettingZoo environments (``commaware.team``)."""

from __future__ import annotations

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo", reason="the team extra: pip install commaware[team]")
import commaware  # noqa: E402
from commaware import team as team_env  # noqa: E402
from commaware.team import learning, tracking  # noqa: E402
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, parallel_seed_test, seed_test  # noqa: E402

SMALL = {"map_shape": 8, "x": (0.0, 20.0), "y": (0.0, 20.0), "base_station": (14.1, 14.1), "prior_fraction": 0.02}


@pytest.mark.parametrize("mod", [tracking, learning])
def test_pettingzoo_api(mod):
    parallel_api_test(mod.parallel_env(max_cycles=30), num_cycles=30)
    api_test(mod.env(max_cycles=20), num_cycles=20)
    seed_test(lambda: mod.env(max_cycles=10), num_cycles=10)
    parallel_seed_test(lambda: mod.parallel_env(max_cycles=10), num_cycles=10)
    max_cycles_test(mod)


def test_discrete_actions_and_the_split_preset():
    env = tracking.parallel_env(scenario="team_split", action_type="discrete", max_cycles=5)
    parallel_api_test(env, num_cycles=5)
    obs, _ = env.reset(seed=1)
    assert obs["robot_0"]["others"].shape == (1, 2)


def test_one_robot_is_the_single_robot_env():
    team = commaware.Team("paper_tracking", threshold_db=-40.0, **SMALL)
    sim = commaware.Sim(commaware.Scenario("paper_tracking", threshold_db=-40.0, **SMALL))
    (to,), (ti,), _ = team.reset(3)
    o, i = sim.reset(3)
    assert ti == i and all(np.array_equal(to[k], o[k]) for k in o)
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = rng.uniform(-1, 1, size=2)
        o, r, _, _, i = sim.step(a)
        (to,), tr, (term,), (ti,), team_info = team.step(a[None])
        assert (tr, term, ti) == (r, r, i)
        assert all(np.array_equal(to[k], o[k]) for k in o)
        assert team_info["trace_p"] == i["trace_p"]


def test_shared_reward_and_per_robot_terms():
    env = tracking.parallel_env(max_cycles=8)
    env.reset(seed=0)
    for _ in range(8):
        _, rewards, _, trunc, infos = env.step(env.planner_actions("sequential", "trace_p"))
    assert len(set(rewards.values())) == 1
    terms = [infos[a]["term"] for a in env.possible_agents]
    assert rewards["robot_0"] == pytest.approx(sum(terms), rel=1e-12)
    assert all(trunc.values()) and env.agents == []
    assert infos["robot_1"]["team"]["n_received"] <= 2


def test_bad_input_raises_value_errors_naming_it():
    with pytest.raises(ValueError, match="n_robots"):
        commaware.Team("team_tracking", n_robots=9)
    with pytest.raises(ValueError, match="robot_starts"):
        commaware.Team("team_tracking", n_robots=3)
    with pytest.raises(ValueError, match="did you mean"):
        commaware.Team("team_tracking", n_robot=2)
    with pytest.raises(ValueError, match="task"):
        team_env.parallel_env(task="dance")
    t = commaware.Team("team_tracking")
    with pytest.raises(ValueError, match="reset"):
        t.step(np.zeros((2, 2)))
    t.reset(0)
    with pytest.raises(ValueError, match="actions"):
        t.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="team"):
        t.planner_actions("joint", "tgt")
    with pytest.raises(ValueError, match="horizon"):
        t.planner_actions("sequential", "trace_p", horizon=4)
    env = tracking.parallel_env(max_cycles=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        env.step({"robot_0": np.zeros(2)})


def test_team_evaluation_is_paired_and_steps_to_reach_counts_from_one():
    from baselines import team as team_eval

    out = team_eval.evaluate("team_tracking", ["independent:tgt", "random"], range(10_000, 10_002), {})
    assert [e["seed"] for e in out["runs"]["random"]] == [10_000, 10_001]
    assert all(len(e["anmse"]) == 200 for e in out["runs"]["independent:tgt"])
    eps = [{"seed": 1, "anmse": [0.5, 0.3, 0.1]}, {"seed": 2, "anmse": [0.5, 0.4, 0.3]}]
    ref = [{"seed": 1, "final_anmse": 0.3}, {"seed": 2, "final_anmse": 0.2}]
    assert team_eval.steps_to_reach(eps, ref).tolist() == [2.0, float("inf")]
    with pytest.raises(ValueError, match="paired"):
        team_eval.steps_to_reach(eps, ref[::-1])
