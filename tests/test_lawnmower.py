"""baselines' lawnmower policy: a deterministic boustrophedon sweep whose path length matches the episode's."""

from __future__ import annotations

from typing import Any

import commaware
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


ORACLE_CASES = [
    ("paper_learning", {}),
    ("paper_learning", {"action_type": "discrete"}),
    ("paper_fig2", {"max_episode_steps": 120}),  # u_max = 0.2 m: the cursor sums 0.2 per step
    ("tracking_orbit", {"max_episode_steps": 300}),  # a workspace centred at the origin
    ("paper_learning", {"x": (0.0, 30.0), "max_episode_steps": 80}),  # lanes along y
    ("paper_learning", {"y": (10.0, 25.0), "u_max": 1.7, "max_episode_steps": 60}),
    ("tracking_wall", {"action_type": "discrete", "n_headings": 12, "n_speeds": 3}),  # blocked steps
]


@pytest.mark.parametrize(("preset", "overrides"), ORACLE_CASES)
def test_rust_planner_equals_the_numpy_oracle_bit_for_bit(preset, overrides):
    env = make_env(LEARNING, preset, overrides)
    policy, oracle = make_policy("lawnmower", env), _NumpyLawnmower(env)
    for seed in (10000, 10001):
        obs, _ = env.reset(seed=seed)
        policy.reset(seed)
        oracle.reset(seed)
        start = oracle._lo + 0.5 * (np.asarray(obs["robot"], dtype=np.float64) + 1.0) * (oracle._hi - oracle._lo)
        np.testing.assert_array_equal(policy.plan(start), oracle.plan(start))
        for _ in range(env.unwrapped.scenario.to_dict()["max_episode_steps"] + 5):  # past the end: walks back
            action, _ = policy.predict(obs)
            want, _ = oracle.predict(obs)
            assert type(action) is type(want)
            np.testing.assert_array_equal(action, want)
            obs, *_ = env.step(action)
    # Planned from arbitrary starts too (inside the workspace and outside it).
    rng = np.random.default_rng(0)
    for start in rng.uniform(-60.0, 110.0, size=(20, 2)):
        np.testing.assert_array_equal(policy.plan(start), oracle.plan(start))


def test_vector_env_equals_the_numpy_oracle():
    venv = gym.make_vec(
        LEARNING, num_envs=3, vectorization_mode="vector_entry_point", scenario="paper_learning", max_episode_steps=15
    )
    policy, oracle = make_policy("lawnmower", venv), _NumpyLawnmower(venv)
    obs, _ = venv.reset(seed=10000)
    for _ in range(40):  # two autoresets: every sub-env re-plans
        actions, _ = policy.predict(obs)
        want, _ = oracle.predict(obs)
        assert actions.dtype == want.dtype and actions.shape == want.shape
        np.testing.assert_array_equal(actions, want)
        obs, *_ = venv.step(actions)
    venv.close()


def test_bad_input_is_a_value_error_naming_it():
    env = make_env(LEARNING, "paper_learning")
    policy = make_policy("lawnmower", env)
    with pytest.raises(ValueError, match="start"):
        policy.plan(np.array([np.nan, 1.0]))
    with pytest.raises(ValueError, match="start"):
        policy.plan(np.zeros(3))
    obs, _ = env.reset(seed=1)
    with pytest.raises(ValueError, match="robot"):
        policy.predict({**obs, "robot": np.zeros(3, dtype=np.float32)})
    with pytest.raises(ValueError, match="robot"):
        policy.predict({**obs, "robot": np.array([np.inf, 0.0], dtype=np.float32)})
    with pytest.raises(ValueError, match="time"):
        policy.predict({**obs, "time": np.zeros(2, dtype=np.float32)})
    with pytest.raises(ValueError, match="num_envs"):
        commaware.Lawnmower(env.unwrapped.scenario, 0)
    with pytest.raises(ValueError, match="u_max"):
        commaware.Lawnmower(commaware.Scenario("paper_learning", u_max=1e-3), 1)


class _NumpyLawnmower:
    """The NumPy implementation the Rust planner replaced (baselines/policies.py before it moved to
    ``planning::lawnmower``), verbatim: the brute-force oracle of the actions and plans."""

    def __init__(self, env: Any):
        native = env.unwrapped
        vector = hasattr(native, "planner_actions")
        sc = native.scenario.to_dict()
        self._lo = np.array([sc["x"][0], sc["y"][0]], dtype=np.float64)
        self._hi = np.array([sc["x"][1], sc["y"][1]], dtype=np.float64)
        self._u_max = float(sc["u_max"])
        self._budget = float(sc["max_episode_steps"]) * self._u_max
        self._vector = vector
        self._n = native.num_envs if vector else 1
        self._discrete = sc["action_type"] == "discrete"
        if self._discrete:
            h, n_speeds = int(sc["n_headings"]), int(sc["n_speeds"])
            angles = 2.0 * np.pi * np.arange(h) / h
            speeds = self._u_max * np.arange(1, n_speeds + 1) / n_speeds
            moves = [(0.0, 0.0)] + [(v * np.cos(a), v * np.sin(a)) for a in angles for v in speeds]
            self._controls = np.array(moves, dtype=np.float64)
        self._plans: list[tuple[np.ndarray, np.ndarray] | None] = [None] * self._n
        self._cursor = np.zeros(self._n)

    def reset(self, seed: Any = None) -> None:
        self._plans = [None] * self._n
        self._cursor = np.zeros(self._n)

    def plan(self, start: np.ndarray) -> np.ndarray:
        """The sweep's waypoints from ``start`` [m] (the first row is ``start``), shape (k, 2)."""
        start = np.asarray(start, dtype=np.float64)
        extent = self._hi - self._lo
        along = 0 if extent[0] >= extent[1] else 1  # lanes run along the longer axis
        across = 1 - along
        best: tuple[float, int, np.ndarray] | None = None
        max_lanes = max(1, int(np.ceil(extent[across] / (0.5 * self._u_max))))
        for n in range(1, max_lanes + 1):
            s = extent[across] / n
            m = 0.5 * min(s, 0.5 * extent[along])
            a0, a1 = self._lo[along] + m, self._hi[along] - m
            lanes = self._lo[across] + s * (np.arange(n) + 0.5)
            candidates = []
            for flip_lanes in (False, True):
                for flip_dir in (False, True):
                    pts = []
                    for j, c in enumerate(lanes[::-1] if flip_lanes else lanes):
                        ends = (a0, a1) if (j % 2 == 0) != flip_dir else (a1, a0)
                        for e in ends:
                            p = np.empty(2)
                            p[along], p[across] = e, c
                            pts.append(p)
                    candidates.append(np.array(pts))
            path = min(candidates, key=lambda w: float(np.linalg.norm(w[0] - start)))
            way = np.vstack([start, path])
            length = float(np.sum(np.linalg.norm(np.diff(way, axis=0), axis=1)))
            gap = abs(length - self._budget)
            if best is None or gap < best[0]:
                best = (gap, n, way)
        assert best is not None
        return best[2]

    def _point(self, i: int, arc: float) -> np.ndarray:
        way, cum = self._plans[i]  # type: ignore[misc]
        total = cum[-1]
        if total <= 0.0:
            return way[0]
        arc = arc % (2.0 * total)
        if arc > total:  # walking the path back
            arc = 2.0 * total - arc
        k = int(np.clip(np.searchsorted(cum, arc, side="right") - 1, 0, len(way) - 2))
        seg = cum[k + 1] - cum[k]
        w = 0.0 if seg <= 0.0 else (arc - cum[k]) / seg
        return way[k] + w * (way[k + 1] - way[k])

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        robot = np.asarray(observation["robot"], dtype=np.float64).reshape(self._n, 2)
        time = np.asarray(observation["time"], dtype=np.float64).reshape(self._n)
        q = self._lo + 0.5 * (robot + 1.0) * (self._hi - self._lo)
        actions = []
        for i in range(self._n):
            if self._plans[i] is None or time[i] == 0.0:
                way = self.plan(q[i])
                cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(way, axis=0), axis=1))])
                self._plans[i] = (way, cum)
                self._cursor[i] = 0.0
            self._cursor[i] += self._u_max
            u = self._point(i, self._cursor[i]) - q[i]
            norm = float(np.linalg.norm(u))
            if norm > self._u_max:
                u *= self._u_max / norm
            if self._discrete:
                actions.append(int(np.argmin(np.linalg.norm(self._controls - u, axis=1))))
            else:
                actions.append(np.clip(u / self._u_max, -1.0, 1.0).astype(np.float32))
        if self._vector:
            return np.asarray(actions), state
        return actions[0], state
