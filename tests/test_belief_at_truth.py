"""The belief is read where the truth is (issue 8): reward, p_connect and planners at the truth cell's centre;
the observation entries a policy needs (target relative to the robot, time, gamma)."""

from __future__ import annotations

import commaware
import gymnasium as gym
import numpy as np
import pytest

from tests.test_envs import SMALL

IDS = list(commaware.ENV_IDS)


def truth_at(env, q):
    s = env.unwrapped.render_state()
    (x0, x1), (y0, y1) = s["x"], s["y"]
    ny, nx = s["truth_snr_db"].shape
    j = min(int((q[0] - x0) / (x1 - x0) * nx), nx - 1)
    i = min(int((q[1] - y0) / (y1 - y0) * ny), ny - 1)
    return s["truth_snr_db"][i, j]


def test_the_unaware_parking_spot_is_known_to_be_disconnected():
    # The repro of issue 8: seed 10000, the unaware planner parks 0.28 m from the centre of a
    # measured truth cell whose true SNR is -55.02 dB (threshold -55). Read at the continuous
    # position the belief said -54.0 dB, p_connect 0.9996 and paid reward 1.0 every step while
    # every packet was dropped. Read at the cell centre it knows the cell exactly.
    env = gym.make("commaware/TargetTracking-v0")
    env.reset(seed=10000)
    for _ in range(60):
        _, reward, _, _, info = env.step(env.unwrapped.planner_action("unaware"))
    q = env.unwrapped.render_state()["trajectory"][-1]
    np.testing.assert_allclose(q, [14.07, 16.54], atol=0.01)
    assert truth_at(env, q) < -55.0
    assert not info["received"]
    assert info["p_connect"] == 0.0
    assert reward == 0.0
    assert info["expected_innovation"] == 0.0


@pytest.mark.parametrize("env_id", IDS)
def test_p_connect_decides_like_reception_on_every_revisited_cell(env_id):
    # A revisited (or stayed-in) cell is measured, so without a nugget its P(connected) is the
    # step function of the true SNR: > 0.5 iff the packet is received.
    # The cases are fixed by the seeds (the same random walk in every env id): 405 revisits of the 450 steps,
    # 313 of them connected and 92 not, so both sides of the step function are checked.
    env = gym.make(env_id, max_episode_steps=400, u_max=0.4, **SMALL)
    checked = received = 0
    for seed in range(3):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        n = env.unwrapped.render_state()["measurements"].shape[0]
        for _ in range(150):
            _, _, _, _, info = env.step(env.action_space.sample() * 0.5)
            if info["n_measurements"] == n:
                checked += 1
                received += bool(info["received"])
                assert (info["p_connect"] > 0.5) == info["received"]
                assert info["p_connect"] in (0.0, 1.0)
            n = info["n_measurements"]
    assert (checked, received) == (405, 313)


#: Planner -> (revisits checked, of which received) in the fixed episodes below. The planners of J_tgt and J_tot
#: revisit only connected cells; the communication-unaware planner also stays in dead ones (the other side of
#: the check). J_chnl is not among them: it never revisits a cell in these episodes (0 cases).
REVISITS = {"tgt": (54, 54), "tot": (12, 12), "unaware": (46, 16)}


@pytest.mark.parametrize("objective", list(REVISITS))
def test_no_planner_earns_expected_reward_from_a_cell_known_to_be_dead(objective):
    # Along a planner's episode, whenever it stays in or returns to a measured cell, the expected
    # innovation it is paid is zero exactly when that cell is disconnected.
    env = gym.make("commaware/CommAware-v0", **SMALL)
    checked = received = 0
    for seed in range(2):
        env.reset(seed=seed)
        n = env.unwrapped.render_state()["measurements"].shape[0]
        for _ in range(40):
            _, _, _, _, info = env.step(env.unwrapped.planner_action(objective))
            if info["n_measurements"] == n:
                checked += 1
                received += bool(info["received"])
                assert (info["expected_innovation"] > 0.0) == info["received"]
            n = info["n_measurements"]
    assert checked > 0
    assert (checked, received) == REVISITS[objective]


@pytest.mark.parametrize("env_id", IDS)
def test_time_target_relative_and_gamma_entries(env_id):
    env = gym.make(env_id, scenario=commaware.Scenario("paper_tracking", max_episode_steps=8, **SMALL))
    obs, _ = env.reset(seed=1)
    sc = env.unwrapped.scenario.to_dict()
    schedule = commaware.GammaSchedule(sc["gamma_schedule"], sc["gamma"], decay=sc["gamma_decay"])
    for t in range(8):
        assert obs["time"].dtype == np.float32
        assert obs["time"][0] == np.float32(t / 8)
        assert obs in env.observation_space
        if "target" in obs:
            # Both are normalised by the half extent, so the relative entry is their difference.
            np.testing.assert_allclose(obs["target"][5:7], obs["target"][0:2] - obs["robot"], atol=2e-6)
        if env_id == "commaware/CommAware-v0":
            assert obs["gamma"][0] == np.float32(schedule(t))
        else:
            assert "gamma" not in obs
        obs, *_ = env.step(env.action_space.sample())
    assert obs["time"][0] == 1.0
