"""The clairvoyant reference (issue 18): the beam search given the truth, an analysis tool that reads the episode's
truth (P(connected) = 1{true SNR >= T} per truth cell, the target's true path) and leaves the episode unchanged."""

from __future__ import annotations

import commaware as ca
import gymnasium as gym
import numpy as np
import pytest

from baselines.policies import make_policy
from tests.test_envs import SMALL


def cell_of(s, q):
    (x0, x1), (y0, y1) = s["x"], s["y"]
    ny, nx = s["truth_snr_db"].shape
    j = min(int((q[0] - x0) / (x1 - x0) * nx), nx - 1)
    i = min(int((q[1] - y0) / (y1 - y0) * ny), ny - 1)
    return i, j


def test_the_truth_it_reads_is_the_episodes():
    # connected is the true SNR map against T and decides reception; targets are the positions the next steps take.
    env = gym.make("commaware/TargetTracking-v0", max_episode_steps=30, **SMALL)
    env.reset(seed=3)
    env.action_space.seed(3)
    sim = env.unwrapped._sim
    threshold = env.unwrapped.scenario.to_dict()["threshold_db"]
    truth = sim.clairvoyance(8)
    s = sim.render_state()
    np.testing.assert_array_equal(truth["connected"], s["truth_snr_db"] >= threshold)
    assert truth["targets"].shape == (8, 2)
    for h in range(8):
        _, _, _, _, info = env.step(env.action_space.sample())
        np.testing.assert_array_equal(sim.target(), truth["targets"][h])
        q = sim.trajectory()[-1]
        assert info["received"] == truth["connected"][cell_of(s, q)]
    with pytest.raises(ValueError, match="horizon"):
        sim.clairvoyance(0)


def test_its_one_step_decision_is_the_numpy_argmax_over_the_truth():
    # H = 1: the candidate maximising 1{true SNR >= T at q'} tr(Lambda^-1(q', x(t+1))) (J_tgt with the truth's
    # P(connected) and the true next target), first index on ties, from numpy on the truth accessors.
    env = gym.make("commaware/TargetTracking-v0", max_episode_steps=40, **SMALL)
    env.reset(seed=5)
    d = env.unwrapped.scenario.to_dict()
    sensing = ca.SensingModel(eta=d["eta"], eps=d["eps"], rho=d["rho"], r_s=d["r_s"])
    cands = ca.planner_candidates(d["u_max"], d["planner_headings"], d["planner_radii"])
    sim = env.unwrapped._sim
    checked = positive = 0
    for _ in range(30):
        s = sim.render_state()
        truth = sim.clairvoyance(1)
        q = s["trajectory"][-1]
        nxt = q + cands
        (x0, x1), (y0, y1) = s["x"], s["y"]
        inside = (nxt[:, 0] >= x0) & (nxt[:, 0] <= x1) & (nxt[:, 1] >= y0) & (nxt[:, 1] <= y1)
        action = env.unwrapped.clairvoyant_action("tgt", horizon=1)
        if inside.all():
            value = [float(truth["connected"][cell_of(s, p)]) * sensing.info_trace(p, truth["targets"][0]) for p in nxt]
            best = int(np.argmax(value))
            np.testing.assert_allclose(action, cands[best] / d["u_max"], atol=1e-6)
            checked += 1
            positive += max(value) > 0
        env.step(action)
    assert checked >= 20 and positive >= 10, (checked, positive)


def test_calling_it_leaves_the_other_policies_episode_unchanged():
    def run(ask: bool):
        env = gym.make("commaware/TargetTracking-v0", max_episode_steps=25, **SMALL)
        env.reset(seed=9)
        out = []
        for _ in range(25):
            if ask:
                env.unwrapped.clairvoyant_action("tgt", horizon=6, beam_width=4)
            _, r, _, _, info = env.step(env.unwrapped.planner_action("tgt", horizon=6, beam_width=4))
            out.append((r, info["trace_p"], info["received"]))
        return out, env.unwrapped._sim.trajectory()

    (a, ta), (b, tb) = run(False), run(True)
    assert a == b
    np.testing.assert_array_equal(ta, tb)


def test_the_policy_name_and_its_channel_learning_floor():
    env = gym.make("commaware/ChannelLearning-v0", max_episode_steps=8, **SMALL)
    pol = make_policy("clairvoyant:horizon=4,beam_width=8", env)
    env.reset(seed=2)
    for _ in range(6):
        action, _ = pol.predict(None)
        np.testing.assert_array_equal(action, env.unwrapped.planner_action("chnl", horizon=4, beam_width=8))
        env.step(action)
    with pytest.raises(ValueError, match="value"):
        make_policy("clairvoyant:value=x", env)
    with pytest.raises(ValueError, match="beam_width"):
        make_policy("clairvoyant:beam_width=0", env)
    venv = gym.make_vec("commaware/TargetTracking-v0", num_envs=2, vectorization_mode="vector_entry_point", **SMALL)
    with pytest.raises(ValueError, match="vector"):
        make_policy("clairvoyant", venv)
