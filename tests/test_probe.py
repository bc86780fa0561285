"""train.probe (the supervised probe of the observation) and train.ladder's batched evaluation (issue 19)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from baselines.policies import make_policy
from baselines.runner import make_env, run_episode
from tests.test_envs import SMALL
from train.config import parse_config
from train.ladder import RUNGS, evaluate_batched
from train.probe import build_net, collect, fit, map_lookup

TRACKING = "commaware/TargetTracking-v0"
KWARGS = {**SMALL, "max_episode_steps": 12}


def test_map_lookup_is_the_cell_containing_the_position():
    rng = np.random.default_rng(0)
    maps = rng.random((50, 5, 6, 4)).astype(np.float32)
    pos = rng.uniform(-1.2, 1.2, (50, 2))
    got = map_lookup(maps, pos, channel=3)
    for i in range(50):  # brute force: the cell whose [lo, hi) interval holds the position, edges clipped
        x = (pos[i, 0] + 1) / 2 * 4
        y = (pos[i, 1] + 1) / 2 * 6
        col = min(max(int(np.floor(x)), 0), 3)
        row = min(max(int(np.floor(y)), 0), 5)
        assert got[i] == maps[i, 3, row, col]


def test_collect_labels_are_the_planners_action_and_the_map_at_the_robot():
    data = collect(TRACKING, [3, 4], explore=0.0, every=3, **KWARGS)
    assert len(data["action"]) == 2 * 4  # steps 0, 3, 6, 9 of 12, two worlds, step-major
    # explore=0: the behaviour is the greedy planner; replay world 4 in a single env
    env = gym.make(TRACKING, **KWARGS)
    obs, _ = env.reset(seed=4)
    for t in range(12):
        label = env.unwrapped.planner_action("tgt")
        if t % 3 == 0:
            row = 2 * (t // 3) + 1
            np.testing.assert_array_equal(data["action"][row], label)
            np.testing.assert_array_equal(data["obs"]["maps"][row], obs["maps"])
            h, w = obs["maps"].shape[1:]
            col = int((obs["robot"][0] + 1) / 2 * w)
            r = int((obs["robot"][1] + 1) / 2 * h)
            assert data["p_robot"][row, 0] == obs["maps"][2, min(r, h - 1), min(col, w - 1)]
        obs, *_ = env.step(label)
    with pytest.raises(ValueError, match="explore"):
        collect(TRACKING, [3], explore=1.5, **KWARGS)


def test_the_probe_network_fits_its_training_labels():
    cfg = parse_config(
        {
            TRACKING: {
                "n_envs": 2,
                "n_timesteps": 64,
                "policy": "train.policies.MapPolicy",
                "policy_kwargs": "dict(net_arch=dict(pi=[16], vf=[16]), "
                "features_extractor_kwargs=dict(channels=(8,), features_dim=16))",
                "env_kwargs": {k: list(v) if isinstance(v, tuple) else v for k, v in KWARGS.items()},
            }
        }
    )
    train = collect(TRACKING, [0, 1, 2, 3], every=1, **KWARGS)
    val = collect(TRACKING, [9000, 9001], every=1, **KWARGS)
    env = gym.make(TRACKING, **KWARGS)
    net = build_net(cfg, env.observation_space, env.action_space, 1, seed=0)
    history = fit(net, train, val, "p_robot", epochs=30, lr=3e-3, batch_size=16)
    assert history[-1]["train_mse"] < 0.5 * history[0]["train_mse"]


def test_batched_evaluation_equals_the_harness():
    seeds = [9000, 9001, 9002]
    got = evaluate_batched(TRACKING, KWARGS, seeds, lambda o, v: v.unwrapped.planner_actions("tgt"))
    env = make_env(TRACKING, None, KWARGS)
    policy = make_policy("greedy_tgt", env)
    want = [run_episode(env, policy, s).mean_trace_p for s in seeds]
    np.testing.assert_allclose(got, want, rtol=1e-12)  # the same steps; only the summation order differs


def test_every_rung_is_a_valid_scenario():
    for overrides in RUNGS.values():
        gym.make(TRACKING, scenario="paper_tracking", **overrides).reset(seed=0)


def test_egocentric_crop_is_the_window_around_the_robots_cell():
    import torch
    from gymnasium import spaces

    from train.extractors import MapCNN

    space = spaces.Dict(
        {
            "maps": spaces.Box(-1, 1, (3, 6, 5), np.float32),
            "robot": spaces.Box(-1, 1, (2,), np.float32),
            "time": spaces.Box(0, 1, (1,), np.float32),
        }
    )
    ext = MapCNN(space, channels=(4,), features_dim=8, egocentric=5)
    rng = np.random.default_rng(1)
    maps = rng.random((20, 3, 6, 5)).astype(np.float32)
    robot = rng.uniform(-1, 1, (20, 2)).astype(np.float32)
    robot[0] = (-1.0, -1.0)  # corners: most of the window is outside
    robot[1] = (0.9999, 0.9999)
    got = ext.crop(torch.as_tensor(maps), torch.as_tensor(robot)).numpy()
    for i in range(20):  # brute force
        col = min(int(np.floor((robot[i, 0] + 1) / 2 * 5)), 4)
        row = min(int(np.floor((robot[i, 1] + 1) / 2 * 6)), 5)
        assert map_lookup(maps[i : i + 1], robot[i : i + 1], channel=1)[0] == maps[i, 1, row, col]
        for a in range(5):
            for b in range(5):
                r, c = row - 2 + a, col - 2 + b
                want = maps[i, :, r, c] if 0 <= r < 6 and 0 <= c < 5 else np.zeros(3)
                np.testing.assert_array_equal(got[i, :, a, b], want)
    # The layout of the committed agents' crop, an (N, S, S, C) array viewed as (N, C, S, S): the convolution's
    # rounding depends on it, so the features are bit for bit those of a brute-force crop in that layout.
    want = np.ascontiguousarray(got.transpose(0, 2, 3, 1))
    with torch.no_grad():
        same = ext.cnn(torch.as_tensor(want).permute(0, 3, 1, 2))
        assert torch.equal(ext.cnn(ext.crop(torch.as_tensor(maps), torch.as_tensor(robot))), same)
    obs = {"maps": torch.as_tensor(maps), "robot": torch.as_tensor(robot), "time": torch.zeros(20, 1)}
    assert ext(obs).shape == (20, 8 + 3)
    with pytest.raises(ValueError, match="egocentric"):
        MapCNN(space, egocentric=4)


def test_pool_averages_the_blocks_of_the_crop_and_keeps_every_cell():
    import torch
    from gymnasium import spaces

    from train.extractors import MapCNN

    space = spaces.Dict(
        {
            "maps": spaces.Box(-1, 1, (2, 4, 5), np.float32),
            "robot": spaces.Box(-1, 1, (2,), np.float32),
        }
    )
    ext = MapCNN(space, channels=(4,), features_dim=8, egocentric=7, pool=2)
    seen = {}
    ext.cnn.register_forward_hook(lambda m, inp, out: seen.update(x=inp[0]))
    rng = np.random.default_rng(2)
    maps = torch.as_tensor(rng.random((6, 2, 4, 5)).astype(np.float32))
    robot = torch.as_tensor(rng.uniform(-1, 1, (6, 2)).astype(np.float32))
    assert ext({"maps": maps, "robot": robot}).shape == (6, 8 + 2)
    crop = ext.crop(maps, robot).numpy()  # (6, 2, 7, 7)
    got = seen["x"].numpy()
    assert got.shape == (6, 2, 4, 4)  # ceil(7 / 2): the last row and column are a block of their own
    for a in range(4):  # brute force: the mean of the cells of each block, the partial ones over what they hold
        for b in range(4):
            want = crop[:, :, 2 * a : 2 * a + 2, 2 * b : 2 * b + 2].mean(axis=(2, 3))
            np.testing.assert_allclose(got[:, :, a, b], want, rtol=1e-6)
    assert MapCNN(space, channels=(4,), features_dim=8, egocentric=7).pool == 1  # the default: no pooling
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="pool"):
            MapCNN(space, egocentric=7, pool=bad)


def test_target_channel_marks_the_predicted_targets_cell():
    import torch
    from gymnasium import spaces

    from train.extractors import MapCNN

    space = spaces.Dict(
        {
            "maps": spaces.Box(-1, 1, (2, 4, 4), np.float32),
            "robot": spaces.Box(-1, 1, (2,), np.float32),
            "target": spaces.Box(-3, 3, (7,), np.float32),
        }
    )
    ext = MapCNN(space, channels=(4,), features_dim=8, egocentric=7, target_channel=True)
    seen = {}
    ext.cnn.register_forward_hook(lambda m, inp, out: seen.update(x=inp[0]))
    target = torch.zeros(2, 7)
    target[0, :2] = torch.tensor([-0.9, 0.6])  # cell (row 3, col 0)
    target[1, :2] = torch.tensor([2.5, -2.5])  # outside: clipped to (row 0, col 3)
    robot = torch.tensor([[-0.9, 0.6], [0.1, 0.1]])  # cells (3, 0) and (2, 2): the crop's centre is (3, 3)
    ext({"maps": torch.zeros(2, 2, 4, 4), "robot": robot, "target": target})
    marker = seen["x"][:, 2].numpy()
    assert marker.sum() == 2
    assert marker[0, 3, 3] == 1  # on the robot's cell
    assert marker[1, 3 - 2 + 0, 3 - 2 + 3] == 1  # map (0, 3) relative to the robot's (2, 2)


def test_curves_reads_the_validation_history_and_its_baselines(tmp_path):
    """train.curves: the agent's curve and each baseline's level from validation.json, the metric from its keys."""
    import json

    from train.curves import curves, main

    history = [
        {"num_timesteps": 0.0, "episode_return": 10.0, "greedy_tot_episode_return": 90.0, "diff_vs_best": 80.0},
        {"num_timesteps": 2048.0, "episode_return": 30.5, "greedy_tot_episode_return": 90.0, "diff_vs_best": 59.5},
    ]
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "validation.json").write_text(json.dumps(history))
    got = curves(tmp_path / "run")
    assert got["metric"] == "episode_return" and got["steps"] == [0, 2048] and got["values"] == [10.0, 30.5]
    assert got["baselines"] == {"greedy_tot": 90.0}
    assert main([str(tmp_path / "run"), "--out", str(tmp_path / "c.png")]) == 0
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "run" / "validation.json").write_text("[]")
    with pytest.raises(ValueError, match="no validation"):
        curves(tmp_path / "run")
