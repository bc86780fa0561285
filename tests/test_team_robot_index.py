"""``robot_index=True`` of the team envs (``commaware.team.TeamEnv``, ``commaware.team.vector.TeamVectorEnv``): each
robot's one-hot index in its observation; the default leaves the observation as it was."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="the team extra: pip install commaware[team]")
from commaware import _core
from commaware.team import TeamEnv, learning, tracking
from commaware.team.vector import TeamVectorEnv
from pettingzoo.test import parallel_api_test, parallel_seed_test

from tests.test_team_batch import SMALL, _equal

# SMALL: 20 m x 20 m, T = -40 dB: packets drop, so the observations vary between robots.


def _without_index(obs):
    return {k: v for k, v in obs.items() if k != "index"}


@pytest.mark.parametrize("mod", [tracking, learning])
def test_pettingzoo_api_with_the_robot_index(mod):
    parallel_api_test(mod.parallel_env(max_cycles=20, robot_index=True), num_cycles=20)
    parallel_seed_test(lambda: mod.parallel_env(max_cycles=10, robot_index=True), num_cycles=10)


@pytest.mark.parametrize("n", [1, 3])
def test_the_index_is_the_robots_one_hot_and_everything_else_is_the_default_bit_for_bit(n):
    kw = {"scenario": "team_tracking", "n_robots": n, "max_cycles": 6, **SMALL}
    plain, indexed = TeamEnv(**kw), TeamEnv(robot_index=True, **kw)
    team = _core.Team("team_tracking", task="target_tracking", n_robots=n, max_episode_steps=6, **SMALL)
    for a in plain.possible_agents:
        assert "index" not in plain.observation_space(a).spaces
        assert indexed.observation_space(a)["index"].shape == (n,)
        want = {k: v for k, v in indexed.observation_space(a).spaces.items() if k != "index"}
        assert plain.observation_space(a).spaces == want
    rng = np.random.default_rng(2)
    got_plain, got_indexed = plain.reset(seed=4), indexed.reset(seed=4)
    # The default env's observation is the Rust team's, as before the option (its episode seed: the env's draw).
    raw = team.reset(int(np.random.default_rng(4).integers(0, 2**63)))
    assert _equal(got_plain[0], dict(zip(plain.possible_agents, raw[0], strict=True)))
    steps = [(got_plain, got_indexed)]
    while plain.agents:
        a = {x: rng.uniform(-1, 1, 2).astype(np.float32) for x in plain.agents}
        raw = team.step(np.asarray([a[x] for x in plain.agents], dtype=np.float64))
        steps.append((plain.step(a), indexed.step(a)))
        assert _equal(steps[-1][0][0], dict(zip(plain.possible_agents, raw[0], strict=True)))
    for p, q in steps:
        for i, x in enumerate(plain.possible_agents):
            assert _equal(p[0][x], _without_index(q[0][x]))
            one_hot = np.zeros(n, dtype=np.float32)
            one_hot[i] = 1.0
            assert _equal(q[0][x]["index"], one_hot)
            assert indexed.observation_space(x).contains(q[0][x])
        assert _equal(p[1:], q[1:])  # rewards, terminations, truncations, infos


def test_vector_env_with_the_index_is_supersuits_of_the_indexed_team_and_the_default_is_unchanged():
    ss = pytest.importorskip("supersuit")
    m, cycles, n = 2, 3, 3
    kw = {"scenario": "team_tracking", "max_cycles": cycles, "n_robots": n, **SMALL}
    indexed = TeamVectorEnv(m, num_threads=1, robot_index=True, **kw)
    plain = TeamVectorEnv(m, num_threads=1, **kw)
    reference = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(TeamEnv(robot_index=True, **kw)), m, num_cpus=0, base_class="gymnasium"
    )
    assert indexed.single_observation_space == reference.observation_space
    assert "index" not in plain.single_observation_space.spaces
    rng = np.random.default_rng(3)
    got, want, base = indexed.reset(seed=7), reference.reset(seed=7), plain.reset(seed=7)
    steps = [(got, want, base)]
    for _ in range(2 * cycles + 1):  # two autoresets
        a = rng.uniform(-1, 1, size=(m * n, 2)).astype(np.float32)
        steps.append((indexed.step(a), reference.step(a), plain.step(a)))
    assert sum("terminal_observation" in i for s in steps for i in s[0][-1]) == 2 * m * n
    for got, want, base in steps:
        assert _equal(got, want)
        assert _equal(got[0]["index"], np.tile(np.eye(n, dtype=np.float32), (m, 1)))
        assert _equal(_without_index(got[0]), base[0]) and _equal(got[1:-1], base[1:-1])
        for gi, bi in zip(got[-1], base[-1], strict=True):
            if "terminal_observation" in gi:
                assert _equal(_without_index(gi["terminal_observation"]), bi["terminal_observation"])
                assert gi["terminal_observation"]["index"].shape == (n,)
            assert _equal(
                {k: v for k, v in gi.items() if k != "terminal_observation"},
                {k: v for k, v in bi.items() if k != "terminal_observation"},
            )


def test_bad_robot_index_raises_type_error_naming_it():
    with pytest.raises(TypeError, match="robot_index"):
        TeamEnv(robot_index=1)
    with pytest.raises(TypeError, match="robot_index"):
        TeamVectorEnv(1, robot_index="yes")


def test_an_indexed_agent_runs_in_the_plain_evaluation_env_and_reads_the_index(tmp_path):
    """``baselines.team.TeamSB3Policy`` adds the index an agent trained with ``robot_index=True`` expects, so it runs
    paired with the planners; the untrained network's actions change with the index alone."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from baselines import team as team_eval
    from train import team as team_train
    from train.policies import MapPolicy

    small = {**SMALL, "max_episode_steps": 5}
    venv = team_train.make_vec_env(1, 0, "team_tracking", robot_index=True, **small)
    PPO(MapPolicy, venv, device="cpu", seed=0, policy_kwargs=team_train.POLICY_KWARGS).save(tmp_path / "model.zip")
    policy = team_eval.TeamSB3Policy(tmp_path)
    assert policy.indexed
    env = TeamEnv(scenario="team_tracking", **small)
    obs, _ = env.reset(seed=0)
    same = {a: obs["robot_0"] for a in env.possible_agents}  # both robots see robot 0's observation
    acts = policy.actions(env, same)
    assert not np.array_equal(acts["robot_0"], acts["robot_1"])
    res = team_eval.evaluate("team_tracking", [f"team_sb3:{tmp_path}"], [10_000], small, plots=False)
    assert res.records[0].n_steps == 5 and np.isfinite(res.records[0].mean_trace_p)


@pytest.mark.slow
def test_train_team_robot_index_trains_an_indexed_agent(tmp_path):
    """``python -m train.team --robot-index``: the option reaches the vector env and the agent's record."""
    pytest.importorskip("stable_baselines3")
    import json

    from baselines import team as team_eval
    from train import team as team_train

    out = tmp_path / "run"
    argv = ["--out", str(out), "--total-timesteps", "2048", "--checkpoint-freq", "2048", "--robot-index"]
    assert team_train.main(argv) == 0
    progress = json.loads((out / "checkpoints" / "2048" / "progress.json").read_text())
    assert progress["overrides"] == {"reward_mode": "neg_trace_p", "robot_index": True}
    policy = team_eval.TeamSB3Policy(out / "checkpoints" / "2048")
    assert policy.indexed and policy.model.observation_space["index"].shape == (2,)
