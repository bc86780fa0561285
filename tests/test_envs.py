"""The single Gymnasium environments: checkers, spaces, determinism, pickling, bad input, planners, truth maps."""

from __future__ import annotations

import hashlib
import pickle
import subprocess
import sys

import commaware
import commaware.envs
import gymnasium as gym
import numpy as np
import pytest
from commaware import scenarios
from gymnasium.utils.env_checker import check_env

IDS = list(commaware.ENV_IDS)
ACTION_TYPES = ["continuous", "discrete"]
OBJECTIVES = ["chnl", "tgt", "tot", "unaware", "chnl_optimal"]
INFO_KEYS = {
    "received",
    "trace_p",
    "expected_innovation",
    "realized_innovation",
    "p_connect",
    "anmse",
    "anmse_realized",
    "prediction_mse",
    "n_measurements",
    "moved",
}

#: A small world for tests whose behaviour does not depend on the size (20 m x 20 m, 8 x 8 maps).
SMALL = {
    "x": (0.0, 20.0),
    "y": (0.0, 20.0),
    "base_station": (14.1, 14.1),
    "map_shape": (8, 8),
    "prior_fraction": 0.02,
    "target_x0": (5.0, 5.0),
    "threshold_db": -45.0,
}


def rollout_digest(env: gym.Env, seed: int, steps: int) -> str:
    """sha256 of every observation, reward and info of a seeded random rollout (bit-exact)."""
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    for t in range(steps):
        for key in sorted(obs):
            h.update(obs[key].tobytes())
        h.update(repr(sorted(info.items())).encode())
        if t == steps - 1:
            break
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        h.update(np.float64(reward).tobytes())
        if terminated or truncated:
            obs, info = env.reset()
    return h.hexdigest()


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("action_type", ACTION_TYPES)
def test_gymnasium_check_env(env_id, action_type):
    env = gym.make(env_id, action_type=action_type)
    check_env(env.unwrapped)  # warnings are errors (pyproject filterwarnings)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_registration(env_id):
    spec = gym.spec(env_id)
    assert spec.entry_point.startswith("commaware.envs:")
    assert spec.vector_entry_point.startswith("commaware.vector:")
    preset = commaware.ENV_IDS[env_id][1]
    assert spec.max_episode_steps == scenarios.PRESETS[preset]["max_episode_steps"] == 200


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("action_type", ACTION_TYPES)
def test_observations_stay_in_their_spaces_over_long_rollouts(env_id, action_type):
    env = gym.make(env_id, action_type=action_type)
    obs, info = env.reset(seed=1)
    assert set(info) == INFO_KEYS
    env.action_space.seed(1)
    steps = 0
    while steps < 250:
        action = env.action_space.sample()
        if action_type == "continuous" and steps % 3 == 0:
            action = action * 3.0  # outside the box: clipped radially into the disk
        obs, reward, terminated, truncated, info = env.step(action)
        steps += 1
        assert env.observation_space.contains(obs), {k: (v.min(), v.max()) for k, v in obs.items()}
        assert np.isfinite(reward)
        assert set(info) == INFO_KEYS
        assert not terminated
        if truncated:
            assert steps == 200
            obs, info = env.reset()
    has_target = env_id != "commaware/ChannelLearning-v0"
    assert ("target" in obs) == has_target


def test_time_limit_truncates_at_max_episode_steps():
    env = gym.make("commaware/ChannelLearning-v0", max_episode_steps=5, **SMALL)
    env.reset(seed=0)
    flags = [env.step(env.action_space.sample())[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_gives_bit_equal_rollouts(env_id):
    a = rollout_digest(gym.make(env_id, **SMALL), seed=3, steps=40)
    b = rollout_digest(gym.make(env_id, **SMALL), seed=3, steps=40)
    c = rollout_digest(gym.make(env_id, **SMALL), seed=4, steps=40)
    assert a == b != c


def test_rollouts_are_equal_across_processes():
    code = (
        "import gymnasium as gym, commaware\n"
        "from tests.test_envs import rollout_digest, SMALL\n"
        "print(rollout_digest(gym.make('commaware/CommAware-v0', **SMALL), seed=11, steps=30))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    here = rollout_digest(gym.make("commaware/CommAware-v0", **SMALL), seed=11, steps=30)
    assert out.stdout.strip() == here


def test_reset_without_seed_continues_the_seeded_sequence():
    a = gym.make("commaware/TargetTracking-v0", **SMALL)
    b = gym.make("commaware/TargetTracking-v0", **SMALL)
    a.reset(seed=5)
    b.reset(seed=5)
    oa, _ = a.reset()
    ob, _ = b.reset()
    assert all(np.array_equal(oa[k], ob[k]) for k in oa)


@pytest.mark.parametrize("env_id", IDS)
def test_pickle_round_trip_rebuilds_from_the_config(env_id):
    env = gym.make(env_id, render_mode="rgb_array", alpha=3.0, **SMALL)
    env.reset(seed=2)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.scenario == env.unwrapped.scenario
    assert clone.render_mode == "rgb_array"
    assert rollout_digest(clone, 7, 15) == rollout_digest(env, 7, 15)


def test_every_field_can_be_overridden_by_keyword():
    env = gym.make(
        "commaware/TargetTracking-v0",
        alpha=3.0,
        u_max=2.0,
        map_shape=(16, 8),
        reward_mode="realized",
        obstacles=[(2.0, 2.0, 6.0, 6.0)],
        **{k: v for k, v in SMALL.items() if k != "map_shape"},
    )
    d = env.unwrapped.scenario.to_dict()
    assert (d["alpha"], d["u_max"], d["map_shape"], d["reward_mode"]) == (3.0, 2.0, (16, 8), "realized")
    obs, _ = env.reset(seed=0)
    assert obs["maps"].shape == (5, 16, 8)
    free = obs["maps"][3]
    assert free.min() == 0.0 and free.max() == 1.0  # the obstacle shows in the free-space map


def test_scenario_object_and_presets():
    s = commaware.Scenario("paper_learning", alpha=5.0)
    env = gym.make("commaware/ChannelLearning-v0", scenario=s, u_max=0.5)
    d = env.unwrapped.scenario.to_dict()
    assert (d["alpha"], d["u_max"], d["task"]) == (5.0, 0.5, "channel_learning")
    assert set(scenarios.PRESETS) == {
        "paper_fig2",
        "paper_learning",
        "paper_tracking",
        "tracking_wall",
        "tracking_orbit",
    }
    fig2 = scenarios.PRESETS["paper_fig2"]
    assert (fig2["x"], fig2["y"], fig2["base_station"], fig2["fading"]) == ((-5, 5), (-5, 5), (20, 20), "none")
    learning = scenarios.PRESETS["paper_learning"]
    assert (learning["threshold_db"], learning["prior_fraction"], learning["rician_k"]) == (-55.0, 0.01, 5.0)
    tracking = scenarios.PRESETS["paper_tracking"]
    assert (tracking["alpha"], tracking["eta"], tracking["eps"], tracking["rho"], tracking["r_s"]) == (
        2.0,
        0.05,
        0.01,
        5.0,
        5.0,
    )
    assert scenarios.get("paper_tracking", alpha=1.5)["alpha"] == 1.5
    with pytest.raises(TypeError):
        scenarios.PRESETS["paper_fig2"]["alpha"] = 1.0  # read-only: the numbers live in Rust
    gym.make("commaware/ChannelLearning-v0", scenario="paper_fig2").reset(seed=0)


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"alhpa": 1.0}, "alhpa"),
        ({"alpha": -1.0}, "alpha"),
        ({"alpha": float("nan")}, "alpha"),
        ({"beta": "ten"}, "beta"),
        ({"u_max": 0.0}, "u_max"),
        ({"prior_fraction": 2.0}, "prior_fraction"),
        ({"map_shape": (1, 8)}, "map_shape"),
        ({"threshold_db": float("inf")}, "threshold_db"),
        ({"target_p0": [[1.0, 0.0], [0.0, -1.0]]}, "target_p0"),
        ({"robot_start": (100.0, 0.0)}, "robot_start"),
        ({"reward_mode": "best"}, "reward_mode"),
        ({"action_type": "both"}, "action_type"),
        ({"gamma_decay": 1.5}, "gamma_decay"),
        ({"truth_snr_db": np.zeros(5)}, "truth_snr_db"),
        ({"task": "channel_learning"}, "task"),
        ({"scenario": "paper_x"}, "scenario"),
        ({"scenario": 3}, "scenario"),
    ],
)
def test_bad_scenario_input_is_a_value_error_naming_the_key(kwargs, key):
    with pytest.raises(ValueError, match=key):
        gym.make("commaware/TargetTracking-v0", **kwargs)


def test_unknown_render_mode_is_an_error():
    # (gymnasium.make itself warns first; the class raises.)
    with pytest.raises(ValueError, match="render_mode"):
        commaware.envs.TargetTrackingEnv(render_mode="ascii")


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(3, dtype=np.float32), "shape"),
        (np.zeros((1, 2), dtype=np.float32), "shape"),
        (np.array([np.nan, 0.0], dtype=np.float32), "finite"),
        (np.array([np.inf, 0.0]), "finite"),
        (np.array(["a", "b"]), "dtype"),
        (np.array([1 + 1j, 0j]), "dtype"),
        (np.array([True, False]), "dtype"),
        (None, "action"),
    ],
)
def test_bad_continuous_actions(action, match):
    env = gym.make("commaware/TargetTracking-v0", disable_env_checker=True, **SMALL).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


@pytest.mark.parametrize(
    ("action", "match"),
    [(1.0, "integer"), (np.float32(2), "integer"), (np.array([1, 2]), "shape"), (17, "action"), (-1, "action")],
)
def test_bad_discrete_actions(action, match):
    env = gym.make("commaware/TargetTracking-v0", action_type="discrete", disable_env_checker=True, **SMALL).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
    env.step(np.int64(16))  # the last action is valid


def test_step_before_reset_is_an_error():
    env = gym.make("commaware/TargetTracking-v0", disable_env_checker=True, **SMALL).unwrapped
    with pytest.raises(ValueError, match="reset"):
        env.step(np.zeros(2, dtype=np.float32))


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("action_type", ACTION_TYPES)
def test_planner_actions_are_in_the_action_space(env_id, action_type):
    env = gym.make(env_id, action_type=action_type, **SMALL)
    env.reset(seed=0)
    for objective in OBJECTIVES:
        a = env.unwrapped.planner_action(objective)
        assert env.action_space.contains(a), (objective, a)
        env.step(a)
    env.unwrapped.planner_action("tot", gamma=0.5)
    with pytest.raises(ValueError, match="objective"):
        env.unwrapped.planner_action("best")
    with pytest.raises(ValueError, match="gamma"):
        env.unwrapped.planner_action("tot", gamma=-1.0)


def test_planners_read_the_belief_only_never_the_truth():
    # Two user-supplied truths equal on the cells the robot has measured and different
    # elsewhere give the same belief, hence the same planner decisions.
    ws = commaware.Workspace(x=SMALL["x"], y=SMALL["y"], resolution=0.5)
    d = np.linalg.norm(ws.grid_points() - np.array(SMALL["base_station"]), axis=1)
    base = (-20.0 - 30.0 * np.log10(np.maximum(d, 0.5))).reshape(ws.shape)
    a = gym.make("commaware/CommAware-v0", truth_snr_db=base, **SMALL)
    a.reset(seed=3)
    for _ in range(5):
        a.step(a.unwrapped.planner_action("tot"))
    measured = np.zeros(ws.shape, dtype=bool)
    for p in a.unwrapped.render_state()["measurements"]:
        col, row = ((p - np.array([0.0, 0.0])) / 0.5).astype(int)
        measured[row, col] = True
    other = np.where(measured, base, base + 9.0)
    b = gym.make("commaware/CommAware-v0", truth_snr_db=other, **SMALL)
    b.reset(seed=3)
    for _ in range(5):
        b.step(b.unwrapped.planner_action("tot"))
    for objective in OBJECTIVES:
        np.testing.assert_array_equal(a.unwrapped.planner_action(objective), b.unwrapped.planner_action(objective))


def test_a_user_supplied_snr_map_is_the_ground_truth():
    rng = np.random.default_rng(0)
    truth = -60.0 + 10.0 * rng.standard_normal((30, 40))  # e.g. a measured map, 0.5 m cells
    env = gym.make(
        "commaware/TargetTracking-v0",
        truth_snr_db=truth,
        x=(0.0, 20.0),
        y=(0.0, 15.0),
        base_station=(14.1, 14.1),
        map_shape=(8, 8),
        prior_fraction=0.02,
    )
    env.reset(seed=0)
    state = env.unwrapped.render_state()
    np.testing.assert_array_equal(state["truth_snr_db"], truth)
    for _ in range(10):
        _, _, _, _, info = env.step(env.action_space.sample())
        cell = (np.array(env.unwrapped.render_state()["trajectory"][-1]) / 0.5).astype(int)
        assert info["received"] == (truth[cell[1], cell[0]] >= -55.0)
    with pytest.raises(ValueError, match="truth_snr_db"):
        gym.make("commaware/TargetTracking-v0", truth_snr_db=np.full((30, 40), np.nan))


def test_rewards_follow_the_reward_modes():
    kw = dict(SMALL, robot_start=(8.0, 8.0))
    expected = gym.make("commaware/TargetTracking-v0", **kw)
    realized = gym.make("commaware/TargetTracking-v0", reward_mode="realized", **kw)
    neg_p = gym.make("commaware/TargetTracking-v0", reward_mode="neg_trace_p", **kw)
    for env in (expected, realized, neg_p):
        env.reset(seed=9)
    tr_max = (1 + 1 / 5.0) / 0.01
    for _ in range(10):
        a = np.array([0.5, 0.2], dtype=np.float32)
        _, r1, _, _, i1 = expected.step(a)
        _, r2, _, _, i2 = realized.step(a)
        _, r3, _, _, i3 = neg_p.step(a)
        assert i1 == i2 == i3  # same world, only the reward differs
        assert r1 == pytest.approx(i1["expected_innovation"] / tr_max, rel=1e-12)
        assert r2 == pytest.approx(i2["realized_innovation"] / tr_max, rel=1e-12)
        assert r3 == -i3["trace_p"]
        assert (i2["realized_innovation"] > 0) == i2["received"]
    with pytest.raises(ValueError, match="reward_mode"):
        gym.make("commaware/ChannelLearning-v0", reward_mode="neg_trace_p")


def test_info_metrics_against_numpy():
    env = gym.make("commaware/ChannelLearning-v0", **SMALL)
    env.reset(seed=4)
    for _ in range(3):
        _, _, _, _, info = env.step(env.action_space.sample())
    s = env.unwrapped.render_state()
    ws = commaware.Workspace(x=SMALL["x"], y=SMALL["y"], resolution=0.5)
    belief = commaware.Workspace(x=SMALL["x"], y=SMALL["y"], resolution=2.5)
    centres = belief.grid_points()
    idx = (centres / 0.5).astype(int)
    y_true = s["truth_snr_db"][idx[:, 1], idx[:, 0]]
    mean, var = s["mean_db"].ravel(), s["std_db"].ravel() ** 2
    assert ws.shape == s["truth_snr_db"].shape
    assert info["prediction_mse"] == pytest.approx(np.mean((mean - y_true) ** 2), rel=1e-9)
    assert info["anmse"] == pytest.approx(var.sum() / (y_true**2).sum(), rel=1e-9)
    assert info["anmse_realized"] == pytest.approx(((mean - y_true) ** 2).sum() / (y_true**2).sum(), rel=1e-9)
    assert info["n_measurements"] == len(s["measurements"])


def test_rgb_array_rendering():
    env = gym.make("commaware/CommAware-v0", render_mode="rgb_array", obstacles=[(2, 2, 5, 5)], **SMALL)
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    for _ in range(3):
        env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == first.shape and frame.std() > 0 and not np.array_equal(frame, first)
    env.close()


def test_human_rendering_draws_without_error():
    import matplotlib

    matplotlib.use("Agg")  # headless: the figure is drawn, no window opens
    env = gym.make("commaware/ChannelLearning-v0", render_mode="human", **SMALL)
    env.reset(seed=0)
    assert env.render() is None
    env.step(env.action_space.sample())
    env.close()


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.make("commaware/TargetTracking-v0", render_mode="rgb_array", max_episode_steps=4, **SMALL)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        done = terminated or truncated
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))


def make_small_tracking() -> gym.Env:
    """A module-level env factory (picklable by reference for spawned processes)."""
    return gym.make("commaware/TargetTracking-v0", **SMALL)


def test_async_vector_env_with_spawn():
    # Each spawned process imports commaware (registering the ids) and builds its env.
    venv = gym.vector.AsyncVectorEnv([make_small_tracking] * 2, context="spawn")
    try:
        obs, _ = venv.reset(seed=0)
        single = gym.make("commaware/TargetTracking-v0", **SMALL)
        o1, _ = single.reset(seed=1)
        np.testing.assert_array_equal(obs["maps"][1], o1["maps"])
        venv.step(venv.action_space.sample())
    finally:
        venv.close()
