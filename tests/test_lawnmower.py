"""baselines' lawnmower policy: a deterministic boustrophedon sweep whose path length matches the episode's."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from baselines.policies import POLICY_NAMES, LawnmowerPolicy, make_policy
from baselines.runner import Chunk, make_env, run_chunk

LEARNING = "commaware/ChannelLearning-v0"


def test_lawnmower_is_registered():
    assert "lawnmower" in POLICY_NAMES
    env = make_env(LEARNING, "paper_learning")
    assert isinstance(make_policy("lawnmower", env), LawnmowerPolicy)
    with pytest.raises(ValueError, match="lawnmower"):
        make_policy("lawnmower:lanes=3", env)


def test_plan_is_a_serpentine_whose_length_matches_the_budget():
    env = make_env(LEARNING, "paper_learning")
    policy = make_policy("lawnmower", env)
    start = np.array([8.25, 47.75])
    way = policy.plan(start)
    np.testing.assert_array_equal(way[0], start)
    lanes = way[1:]
    # Lanes along x (a square workspace), equally spaced in y, alternating direction, inside the workspace.
    ys = lanes[::2, 1]
    np.testing.assert_array_equal(lanes[1::2, 1], ys)
    spacing = np.abs(np.diff(ys))
    np.testing.assert_allclose(spacing, spacing[0])
    assert np.all((lanes >= 0.0) & (lanes <= 50.0))
    # The nearest corner is entered first and the length is the closest to 200 steps x 1 m of all lane counts.
    length = np.sum(np.linalg.norm(np.diff(way, axis=0), axis=1))
    assert abs(length - 200.0) < 0.5 * (50.0 + spacing[0])
    assert np.linalg.norm(lanes[0] - start) <= np.min(np.linalg.norm(lanes[[1, -2, -1]] - start, axis=1))


def test_episode_walks_the_plan_at_full_speed_deterministically():
    a = run_chunk(Chunk(LEARNING, "lawnmower", (10000, 10001), scenario="paper_learning"))
    b = run_chunk(Chunk(LEARNING, "lawnmower", (10000, 10001), scenario="paper_learning"))
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra.positions, rb.positions)
        steps = np.linalg.norm(np.diff(ra.positions, axis=0), axis=1)
        assert np.all(steps <= 1.0 + 1e-6)
        assert np.median(steps) == pytest.approx(1.0, abs=1e-6)  # full speed except at the turns
        assert steps.sum() > 190.0
        assert np.all((ra.positions >= 0.0) & (ra.positions <= 50.0))
        # Every lane of the plan is visited: the robot covers the whole height of the workspace.
        assert np.ptp(ra.positions[:, 1]) > 30.0 and np.ptp(ra.positions[:, 0]) > 30.0


def test_native_vector_env_matches_single_envs():
    steps = 12
    overrides = {"max_episode_steps": steps}
    singles = []
    for i in range(2):
        env = make_env(LEARNING, "paper_learning", overrides)
        policy = make_policy("lawnmower", env)
        obs, _ = env.reset(seed=10000 + i)
        policy.reset(10000 + i)
        robots = []
        for _ in range(steps - 1):
            action, _ = policy.predict(obs)
            obs, *_ = env.step(action)
            robots.append(obs["robot"])
        singles.append(np.array(robots))
    venv = gym.make_vec(
        LEARNING, num_envs=2, vectorization_mode="vector_entry_point", scenario="paper_learning", **overrides
    )
    policy = make_policy("lawnmower", venv)
    obs, _ = venv.reset(seed=10000)
    policy.reset(10000)
    robots = []
    for _ in range(steps + 3):  # past the autoreset: both sub-envs re-plan from their new start
        actions, _ = policy.predict(obs)
        assert actions.shape == (2, 2) and actions.dtype == np.float32
        obs, *_ = venv.step(actions)
        robots.append(obs["robot"])
    venv.close()
    robots = np.array(robots)
    for i in range(2):
        np.testing.assert_array_equal(robots[: steps - 1, i], singles[i])
    assert np.all(np.abs(robots) <= 1.0)


def test_discrete_actions_follow_the_sweep():
    env = make_env(LEARNING, "paper_learning", {"max_episode_steps": 20, "action_type": "discrete"})
    policy = make_policy("lawnmower", env)
    obs, _ = env.reset(seed=10000)
    policy.reset(10000)
    for _ in range(20):
        action, _ = policy.predict(obs)
        assert isinstance(action, int) and 0 <= action < env.action_space.n
        obs, *_ = env.step(action)
    path = np.array(env.unwrapped.render_state()["trajectory"])
    assert np.all((path >= 0.0) & (path <= 50.0))
    assert np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1)) > 15.0  # it moves at (nearly) full speed
