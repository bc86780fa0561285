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
        t.planner_actions("sequential", "chnl", horizon=4)
    env = tracking.parallel_env(max_cycles=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="missing"):
        env.step({"robot_0": np.zeros(2)})


def test_one_robot_team_record_is_the_single_robot_runners():
    """The team harness on one robot gives the single-robot runner's record of the same seed, bit for bit."""
    from baselines import runner
    from baselines import team as team_eval
    from baselines.policies import make_policy, parse_policy

    env = team_env.TeamEnv(scenario="paper_tracking", max_cycles=30)
    policy = team_eval.make_team_policy("independent:tgt", "paper_tracking")
    rec = team_eval.run_episode(env, policy, 10_000, "independent:tgt", "paper_tracking")
    single = runner.make_env("commaware/TargetTracking-v0", "paper_tracking", {"max_episode_steps": 30})
    ref = runner.run_episode(single, make_policy(parse_policy("greedy_tgt"), single), 10_000)
    for key in ("mean_trace_p", "delivery_ratio", "information", "final_anmse", "episode_return"):
        assert getattr(rec, key) == getattr(ref, key), key
    assert np.array_equal(rec.positions, ref.positions) and np.array_equal(rec.target, ref.target)
    assert rec.robots.shape == (1, 31, 2)


def test_team_evaluation_is_paired_on_the_split_with_the_protocols_statistics(tmp_path):
    import json

    from baselines import team as team_eval
    from baselines.evaluate import summarize
    from baselines.seeds import DEV

    out = tmp_path / "run"
    argv = ["--preset", "team_tracking", "--policies", "independent:tgt,random", "--reference", "independent:tgt"]
    argv += ["--episodes", "3", "--out", str(out), "--resamples", "50", "--record", str(tmp_path / "r.json")]
    assert team_eval.main(argv) == 0
    record = json.loads((tmp_path / "r.json").read_text())
    assert record["command"] == "python -m baselines.team " + " ".join(argv)
    per = record["per_episode"]["commaware.team.tracking|team_tracking"]
    assert per["random"]["seed"] == per["independent:tgt"]["seed"] == list(DEV.seeds(3))
    rows = {r["policy"]: r for r in record["summary"]}
    ref, rnd = (np.array(per[p]["mean_trace_p"]) for p in ("independent:tgt", "random"))
    assert rows["random"]["diff_trace_p"] == pytest.approx(np.mean(rnd - ref), rel=1e-12)
    assert np.isfinite(rows["random"]["iqm_trace_p"]) and np.isfinite(rows["random"]["p_better_trace_p"])
    assert (out / "trajectories_commaware.team.tracking_team_tracking.png").is_file()
    assert team_eval.main(argv) == 2  # the record is written once
    # The same worlds for every policy (paired), and every robot's path in the record.
    res = team_eval.evaluate("team_tracking", ["independent:tgt", "sequential:trace_p"], [10_000], plots=False)
    a, b = res.records
    assert np.array_equal(a.robots[:, 0], b.robots[:, 0]) and not np.array_equal(a.robots, b.robots)
    assert np.array_equal(a.target, b.target) and a.robots.shape == (2, 201, 2)
    assert summarize(res.records, "independent:tgt", n_resamples=20)[1]["n_paired"] == 1
    with pytest.raises(ValueError, match="policy"):
        team_eval.make_team_policy("joint:tgt", "team_tracking")


def test_steps_to_reach_counts_from_one():
    from types import SimpleNamespace

    from baselines import team as team_eval

    eps = [SimpleNamespace(seed=1, anmse=[0.5, 0.3, 0.1]), SimpleNamespace(seed=2, anmse=[0.5, 0.4, 0.3])]
    assert team_eval.steps_to_reach(eps, {1: 0.3, 2: 0.2}).tolist() == [2.0, float("inf")]
    with pytest.raises(ValueError, match="paired"):
        team_eval.steps_to_reach(eps, {1: 0.3})


def test_rgb_array_frames_show_every_robot_and_change_as_they_move():
    from commaware.render import _TEAM_COLORS

    env = tracking.parallel_env(render_mode="rgb_array", max_cycles=20)
    env.reset(seed=3)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    for _ in range(10):
        env.step(env.planner_actions("sequential", "trace_p"))
    frame = env.render()
    assert frame.shape == first.shape and not np.array_equal(frame, first)
    # Robot 1's marker is drawn in its colour at its position in the connection-probability panel.
    r0, r1, c0, c1 = env._renderer.panel_boxes()[3]
    (x0, x1), (y0, y1) = env.render_state()["x"], env.render_state()["y"]
    q = env.team.positions()[1]
    col = c0 + (q[0] - x0) / (x1 - x0) * (c1 - c0)
    row = r1 - (q[1] - y0) / (y1 - y0) * (r1 - r0)
    want = np.array([int(_TEAM_COLORS[0][i : i + 2], 16) for i in (1, 3, 5)])
    patch = frame[int(row) - 1 : int(row) + 2, int(col) - 1 : int(col) + 2].reshape(-1, 3).astype(int)
    assert np.abs(patch - want).sum(axis=1).min() <= 6
    env.close()
    with pytest.raises(ValueError, match="render_mode"):
        tracking.parallel_env(render_mode="video")


@pytest.mark.slow
def test_shared_parameter_ppo_trains_on_the_native_and_supersuit_vector_envs_alike_and_resumes(tmp_path):
    """A few thousand robot steps of real SB3 PPO on the native vector env of the team (no mocks): checkpoints
    that load and act, the same seed the same weights (SuperSuit's vector env too), and --resume to a longer
    total."""
    pytest.importorskip("supersuit")
    import json

    import torch

    from baselines import team as team_eval
    from train import team as team_train

    small = {**SMALL, "max_episode_steps": 40, "robot_starts": None}
    kw = {"preset": "team_tracking", "n_teams": 2, "checkpoint_freq": 1024, "overrides": small, "log": lambda s: None}
    summary = team_train.train(tmp_path / "a", 2048, **kw)
    assert summary["num_timesteps"] == 2048 and summary["n_robots"] == 2
    assert sorted(int(p.name) for p in (tmp_path / "a" / "checkpoints").iterdir()) == [1024, 2048]
    team_train.train(tmp_path / "b", 2048, **kw)
    # SuperSuit's vector env gives the native one's steps, so the same weights.
    team_train.train(tmp_path / "c", 2048, vec="supersuit", **kw)
    weights = [team_eval.TeamSB3Policy(tmp_path / r / "checkpoints" / "2048").model.policy.state_dict() for r in "abc"]
    assert all(torch.equal(weights[0][k], w[k]) for w in weights[1:] for k in weights[0])
    res = team_eval.evaluate(
        "team_tracking", [f"team_sb3:{tmp_path / 'a' / 'checkpoints' / '2048'}"], [10_000], small, plots=False
    )
    assert res.records[0].n_steps == 40 and np.isfinite(res.records[0].mean_trace_p)
    again = team_train.train(tmp_path / "a", 3072, resume=True, **kw)
    assert again["num_timesteps"] == 3072 and again["resumes"] == 1
    dest = team_train.export(tmp_path / "a" / "checkpoints" / "3072", "team_tracking", tmp_path / "agents", "cmd")
    agent = json.loads((dest / "agent.json").read_text())
    assert (agent["num_timesteps"], agent["export_command"], agent["n_robots"]) == (3072, "cmd", 2)
    assert (dest / "model.zip").read_bytes() == (tmp_path / "a" / "checkpoints" / "3072" / "model.zip").read_bytes()
