"""The beam search's learned leaf value (``planning::value``, ``commaware.LeafValue``, ``nonmyopic:value=PATH``).

V in Rust against a numpy forward pass of the same weights; the leaf features against numpy from the env's
belief state (the expected-information feature ``leaf_trace_p`` is checked against the filter's own Eq. 16-18 in
the Rust test ``the_leaves_without_a_value_are_the_search_and_a_constant_changes_nothing``); no value and a
constant value change no action; bad value files raise ValueError naming ``value``.
"""

from __future__ import annotations

import json

import commaware as ca
import gymnasium as gym
import numpy as np
import pytest
from scipy.stats import norm

from baselines.leaf_value import load_value, write_value
from baselines.policies import make_policy, parse_policy

F = len(ca.LEAF_FEATURES)
ENV = "commaware/TargetTracking-v0"


def numpy_value(weights, biases, mean, std, scale, offset, x):
    h = (np.asarray(x) - mean) / std
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        h = h @ w.T + b
        if i < len(weights) - 1:
            h = np.tanh(h)
    return offset + scale * h[:, 0]


def random_mlp(rng, widths=(32, 16)):
    dims = [F, *widths, 1]
    weights = [rng.normal(size=(dims[i + 1], dims[i])) / np.sqrt(dims[i]) for i in range(len(dims) - 1)]
    biases = [rng.normal(size=dims[i + 1]) * 0.1 for i in range(len(dims) - 1)]
    return weights, biases, rng.normal(size=F), rng.uniform(0.5, 2.0, size=F)


def test_the_rust_mlp_is_the_numpy_forward_pass():
    rng = np.random.default_rng(7)
    for widths in [(), (8,), (32, 16)]:
        weights, biases, mean, std = random_mlp(rng, widths)
        v = ca.LeafValue(weights, biases, mean, std, -1.7, 0.3)
        x = rng.normal(size=(50, F)) * 3
        want = numpy_value(weights, biases, mean, std, -1.7, 0.3, x)
        np.testing.assert_allclose(v(x), want, rtol=1e-12, atol=1e-12)
        assert v.shapes == [(w.shape[0], w.shape[1]) for w in weights]
    assert np.all(ca.LeafValue.constant(2.5)(x) == 2.5)


def test_bad_weights_raise_value_errors_naming_them():
    rng = np.random.default_rng(1)
    weights, biases, mean, std = random_mlp(rng, (4,))
    with pytest.raises(ValueError, match=r"layers\[0\].weight"):
        ca.LeafValue([weights[0][:, :-1], weights[1]], biases, mean, std)
    with pytest.raises(ValueError, match=r"layers\[1\].weight"):
        ca.LeafValue([weights[0], np.ones((2, 4))], [biases[0], np.zeros(2)], mean, std)
    bad = weights[0].copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"layers\[0\].weight.*finite"):
        ca.LeafValue([bad, weights[1]], biases, mean, std)
    with pytest.raises(ValueError, match="biases"):
        ca.LeafValue(weights, biases[:1], mean, std)
    with pytest.raises(ValueError, match="feature_std"):
        ca.LeafValue(weights, biases, mean, np.zeros(F))
    v = ca.LeafValue(weights, biases, mean, std)
    with pytest.raises(ValueError, match="features"):
        v(np.zeros((3, F - 1)))


def episode(seed=5, steps=30, preset="paper_tracking"):
    env = gym.make(ENV, scenario=preset)
    env.reset(seed=seed)
    for _ in range(steps):
        env.step(env.unwrapped.planner_action("tgt", horizon=12))
    return env


def test_the_leaf_features_are_numpy_of_the_belief():
    env = episode()
    sim = env.unwrapped
    sc = sim.scenario.to_dict()
    a = np.asarray(sc["target_a"]).reshape(2, 2)
    for h, b in [(2, 4), (12, 16), (6, 64)]:
        state = sim.render_state()
        d = sim.planner_leaves("tgt", horizon=h, beam_width=b)
        f = d["features"]
        assert f.shape == (min(b, len(f)), F) and len(f) >= 2
        x_h = np.linalg.matrix_power(a, h) @ state["target_estimate"]  # x^(t+H|t) = A^(H-1) A x^(t|t)
        q = f[:, 4:6]
        robot = state["trajectory"][-1]
        assert np.all(np.linalg.norm(q - robot, axis=1) <= h * sc["u_max"] + 1e-9)
        np.testing.assert_allclose(f[:, 0], max(sc["max_episode_steps"] - state["t"] - h, 0) / sc["max_episode_steps"])
        with np.errstate(divide="ignore"):  # a measured cell: sd 0, P(connected) 0 or 1
            z = (sc["threshold_db"] - f[:, 2]) / f[:, 3]
        np.testing.assert_allclose(f[:, 1], norm.sf(z), rtol=1e-9)
        np.testing.assert_allclose(f[:, 6:8], x_h - q, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f[:, 8], np.linalg.norm(x_h - q, axis=1), rtol=1e-9)
        tr_max = (1 + 1 / sc["rho"]) / sc["eps"]
        sensing = [
            ca.sensing_info_trace(qi, x_h, eta=sc["eta"], eps=sc["eps"], rho=sc["rho"], r_s=sc["r_s"]) / tr_max
            for qi in q
        ]
        np.testing.assert_allclose(f[:, 9], sensing, rtol=1e-9)
        p = state["target_cov"]
        np.testing.assert_allclose(f[:, 11:14], np.tile([p[0, 0], p[1, 1], p[0, 1]], (len(f), 1)))
        assert np.all(f[:, 10] > 0)
        assert np.all(np.diff(d["values"]) <= 0), "beam order"
        np.testing.assert_array_equal(d["scores"], d["values"])


def test_no_value_and_a_constant_value_change_no_action():
    env_a, env_b = episode(seed=11, steps=0), episode(seed=11, steps=0)
    const = ca.LeafValue.constant(-3.75)
    for _ in range(40):
        plain = env_a.unwrapped.planner_action("tgt", horizon=12)
        leaves = env_a.unwrapped.planner_leaves("tgt")
        np.testing.assert_array_equal(leaves["action"], plain)
        np.testing.assert_array_equal(leaves["actions"][leaves["chosen"]], plain)
        assert leaves["chosen"] == 0
        with_const = env_b.unwrapped.planner_action("tgt", horizon=12, value=const)
        np.testing.assert_array_equal(with_const, plain)
        env_a.step(plain)
        env_b.step(with_const)


def test_a_value_decides_among_the_final_paths():
    env = episode(seed=3, steps=10)
    w = np.zeros((1, F))
    w[0, ca.LEAF_FEATURES.index("robot_y")] = 1e3  # the northernmost leaf wins
    v = ca.LeafValue([w], [np.zeros(1)], np.zeros(F), np.ones(F))
    d = env.unwrapped.planner_leaves("tgt", value=v)
    ys = d["features"][:, 5]
    assert d["chosen"] == int(np.argmax(ys))
    np.testing.assert_allclose(d["scores"], d["values"] + 1e3 * ys)
    np.testing.assert_array_equal(env.unwrapped.planner_action("tgt", horizon=12, value=v), d["action"])


def test_the_vector_env_gives_each_sub_envs_chosen_leaf():
    venv = gym.make_vec(ENV, num_envs=3, vectorization_mode="vector_entry_point", scenario="paper_tracking")
    venv.reset(seed=20)
    rng = np.random.default_rng(2)
    v = ca.LeafValue(*random_mlp(rng, (8,)), 0.01, 0.0)
    out = venv.planner_leaves("tgt", value=v)
    np.testing.assert_array_equal(out["actions"], venv.planner_actions("tgt", horizon=12, value=v))
    for i in range(3):
        env = gym.make(ENV, scenario="paper_tracking")
        env.reset(seed=20 + i)
        d = env.unwrapped.planner_leaves("tgt", value=v)
        np.testing.assert_array_equal(out["features"][i], d["features"][d["chosen"]])
        np.testing.assert_array_equal(out["actions"][i], d["action"])


def test_the_policy_loads_a_value_folder_and_rejects_bad_ones(tmp_path):
    rng = np.random.default_rng(3)
    weights, biases, mean, std = random_mlp(rng, (8,))
    folder = tmp_path / "v"
    write_value(folder, weights, biases, mean, std, 0.5, 0.0, {"by": "test"})
    x = rng.normal(size=(5, F))
    np.testing.assert_allclose(load_value(folder)(x), numpy_value(weights, biases, mean, std, 0.5, 0.0, x), rtol=1e-12)
    spec = parse_policy(f"nonmyopic:value={folder},horizon=12,beam_width=16")
    env = episode(seed=4, steps=3)
    policy = make_policy(spec, env)
    want = env.unwrapped.planner_action("tgt", horizon=12, beam_width=16, value=load_value(folder))
    np.testing.assert_array_equal(policy.predict(None)[0], want)
    with pytest.raises(ValueError, match="invalid value"):
        parse_policy(f"nonmyopic:value={tmp_path / 'missing'}")
    with pytest.raises(ValueError, match="horizon >= 2"):
        parse_policy(f"nonmyopic:value={folder},horizon=1")
    data = json.loads((folder / "value.json").read_text())
    for change, match in [
        (lambda d: d["layers"][0]["weight"][0].__setitem__(0, float("nan")), r"value.*layers\[0\].weight"),
        (lambda d: d["layers"][0].__setitem__("weight", [[1.0]]), r"value.*layers\[0\].weight"),
        (lambda d: d.__setitem__("features", ["x"]), "value.*features"),
        (lambda d: d.pop("feature_std"), "value.*feature_std"),
    ]:
        bad = json.loads(json.dumps(data))
        change(bad)
        (tmp_path / "bad.json").write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=match):
            parse_policy(f"nonmyopic:value={tmp_path / 'bad.json'}")
