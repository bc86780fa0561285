"""The greedy planners (Sec. III, Eq. 12-13, 19-21) against a numpy brute force.

The brute force rebuilds the candidate set in numpy, evaluates every objective from the
public building blocks (``pred.predict``, ``ca.sensing_noise_cov``, scipy's ``norm.sf`` as the
Q-function, a fresh ``fit`` for the variance after one more measurement) and takes the argmax.
"""

from __future__ import annotations

import pickle
import time

import commaware as ca
import numpy as np
import pytest
from scipy.stats import norm

BS = (30.0, 30.0)
THETA = (-12.89, 3.0)
ALPHA = 4.0
BETA = 10.0
SENSING = dict(eta=0.05, eps=0.01, rho=5.0, r_s=5.0)
TR_MAX = (1.0 + 1.0 / SENSING["rho"]) / SENSING["eps"]
T_DB = -55.0


def candidates(u_max: float, n_headings: int, n_radii: int) -> np.ndarray:
    """Stay, then rings i (radius u_max (i+1)/n_radii) x headings j (2 pi j / n_headings)."""
    r = u_max * np.arange(1, n_radii + 1) / n_radii
    phi = 2.0 * np.pi * np.arange(n_headings) / n_headings
    ring = np.stack([np.outer(r, np.cos(phi)).ravel(), np.outer(r, np.sin(phi)).ravel()], axis=1)
    return np.vstack([np.zeros((1, 2)), ring])


def path_loss(X: np.ndarray) -> np.ndarray:
    return THETA[0] - 10.0 * THETA[1] * np.log10(np.linalg.norm(X - np.asarray(BS), axis=1))


def make_predictor(rng: np.random.Generator, ws: ca.Workspace, k: int, known: bool = True) -> ca.ChannelPredictor:
    """A predictor fitted to k random free positions with path loss + iid N(0, alpha) residuals."""
    X = random_free(rng, ws, k)
    y = path_loss(X) + rng.normal(0.0, np.sqrt(ALPHA), k)
    if known:
        pred = ca.ChannelPredictor(BS, theta=THETA, alpha=ALPHA, beta=BETA)
    else:
        pred = ca.ChannelPredictor(BS, beta=BETA)
    pred.fit(X, y)
    return pred


def random_free(rng: np.random.Generator, ws: ca.Workspace, n: int) -> np.ndarray:
    out: list[np.ndarray] = []
    while len(out) < n:
        p = rng.uniform([ws.x[0], ws.y[0]], [ws.x[1], ws.y[1]], size=(1, 2))
        if ws.is_free(p)[0] and np.linalg.norm(p[0] - np.asarray(BS)) > 1.0:
            out.append(p[0])
    return np.array(out)


def info_trace(Q: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.array([np.trace(np.linalg.inv(ca.sensing_noise_cov(q, target, **SENSING))) for q in Q])


def brute_values(pred, Q: np.ndarray, objective: str, target=None, gamma=None) -> np.ndarray:
    """Normalised objective values from the public building blocks."""
    mean, var = pred.predict(Q)
    if objective == "chnl":
        return var / pred.alpha_
    p = norm.sf((T_DB - mean) / np.sqrt(var))
    tr = info_trace(Q, np.asarray(target))
    if objective == "tgt":
        return p * tr / TR_MAX
    if objective == "tot":
        return p * tr / TR_MAX + gamma * var / pred.alpha_
    if objective == "unaware":
        return tr / TR_MAX
    raise AssertionError(objective)


def brute_plan(ws, pred, robot, objective, u_max, nh, nr, **kw):
    U = candidates(u_max, nh, nr)
    Q = np.asarray(robot) + U
    free = ws.is_free(Q) & (np.linalg.norm(Q - np.asarray(BS), axis=1) > 1e-6)
    v = np.full(len(U), -np.inf)
    v[free] = brute_values(pred, Q[free], objective, **kw)
    i = int(np.argmax(v))
    return U[i], v[i], v


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def test_candidates_match_numpy():
    np.testing.assert_allclose(ca.planner_candidates(2.0, 12, 3), candidates(2.0, 12, 3), atol=1e-15)
    assert ca.planner_candidates(1.0).shape[1] == 2


@pytest.mark.parametrize("objective", ["chnl", "tgt", "tot", "unaware"])
@pytest.mark.parametrize("known", [True, False])
def test_choice_is_numpy_brute_force_argmax(rng, objective, known):
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0, obstacles=[(10.0, 10.0, 20.0, 14.0), (32.0, 5.0, 36.0, 25.0)])
    for _ in range(8):
        pred = make_predictor(rng, ws, 30, known=known)
        robot = random_free(rng, ws, 1)[0]
        target = robot + rng.normal(0.0, 6.0, 2)
        kw = {"target": target} if objective != "chnl" else {}
        if objective == "tot":
            kw["gamma"] = float(rng.uniform(0.1, 3.0))
        nh, nr, u_max = 12, 3, float(rng.uniform(0.5, 4.0))
        u_np, v_np, all_v = brute_plan(ws, pred, robot, objective, u_max, nh, nr, **kw)
        u, v = ca.plan_step(
            ws,
            pred,
            robot,
            objective,
            u_max,
            sensing=ca.SensingModel(**SENSING),
            n_headings=nh,
            n_radii=nr,
            refine=False,
            **kw,
        )
        # the top two must be separated for the argmax to be well defined in floating point
        top = np.sort(all_v[np.isfinite(all_v)])[-2:]
        if top[1] - top[0] > 1e-9 * max(1.0, abs(top[1])):
            np.testing.assert_allclose(u, u_np, atol=1e-12)
        np.testing.assert_allclose(v, v_np, rtol=1e-9, atol=1e-12)
        u_ref, v_ref = ca.plan_step(
            ws, pred, robot, objective, u_max, sensing=ca.SensingModel(**SENSING), n_headings=nh, n_radii=nr, **kw
        )
        assert v_ref >= v
        assert np.linalg.norm(u_ref) <= u_max * (1 + 1e-12)
        assert ws.is_free((robot + u_ref)[None])[0]
        ov = ca.objective_values(ws, pred, (robot + u_ref)[None], objective, sensing=ca.SensingModel(**SENSING), **kw)
        np.testing.assert_allclose(ov, [v_ref], rtol=1e-12)
        np.testing.assert_allclose(ov, brute_values(pred, (robot + u_ref)[None], objective, **kw), rtol=1e-9)


def test_raw_values_are_the_papers(rng):
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0)
    pred = make_predictor(rng, ws, 25)
    Q = random_free(rng, ws, 40)
    target = np.array([20.0, 22.0])
    mean, var = pred.predict(Q)
    p = norm.sf((T_DB - mean) / np.sqrt(var))
    tr = info_trace(Q, target)
    raw = {
        "chnl": var,
        "tgt": p * tr,
        "tot": p * tr + 0.7 * var,
        "unaware": tr,
    }
    for name, want in raw.items():
        got = ca.objective_values(ws, pred, Q, name, target=target, gamma=0.7, raw=True)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(ca.objective_values(ws, pred, Q, "chnl"), var / ALPHA, rtol=1e-12)


def test_feasibility_with_obstacles(rng):
    obstacles = [(float(x), float(y), float(x) + 3.0, float(y) + 2.0) for x, y in rng.uniform(0, 45, size=(12, 2))]
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0, obstacles=obstacles)
    pred = make_predictor(rng, ws, 20)
    for _ in range(40):
        robot = random_free(rng, ws, 1)[0]
        for objective in ["chnl", "unaware"]:
            u, _ = ca.plan_step(ws, pred, robot, objective, 3.0, target=robot + np.array([4.0, 1.0]))
            assert np.linalg.norm(u) <= 3.0 * (1 + 1e-12)
            assert ws.is_free((robot + u)[None])[0]


def test_chnl_picks_the_largest_variance(rng):
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0)
    # everything known on the left half: the variance grows to the right
    X = np.array([(x, y) for x in np.arange(1.0, 25.0, 2.0) for y in np.arange(1.0, 50.0, 2.0)])
    pred = ca.ChannelPredictor(BS, theta=THETA, alpha=ALPHA, beta=BETA)
    pred.fit(X, path_loss(X))
    u, v = ca.plan_step(ws, pred, (24.0, 25.0), "chnl", 2.0, refine=False)
    U = candidates(2.0, 16, 4)
    var = pred.predict(np.array([24.0, 25.0]) + U)[1]
    assert np.isclose(v * ALPHA, var.max(), rtol=1e-12)
    assert u[0] > 1.5  # straight into the unexplored half


def test_comm_aware_keeps_the_link_unaware_loses_it():
    """A known channel (theta, alpha, beta given, dense exact path-loss data): the robot sits at the
    sweet spot of a static target but just outside the connected disk around the base station."""
    ws = ca.Workspace((0.0, 60.0), (0.0, 60.0), 1.0)
    # dense exact data around the robot's neighbourhood: predictions there are nearly exact
    X = np.array([(x, y) for x in np.arange(34.5, 50.0, 1.0) for y in np.arange(22.5, 38.0, 1.0)])
    pred = ca.ChannelPredictor(BS, theta=THETA, alpha=ALPHA, beta=BETA)
    pred.fit(X, path_loss(X))
    # connected iff distance to the base station <= 10 m
    threshold = THETA[0] - 10.0 * THETA[1] * np.log10(10.0)
    robot0 = np.array([BS[0] + 12.0, BS[1]])
    target = np.array([BS[0] + 17.0, BS[1]])  # r_s = 5 m away, further from the station
    runs = {}
    for objective in ["tgt", "unaware"]:
        robot = robot0.copy()
        p_hist = []
        for _ in range(10):
            u, _ = ca.plan_step(ws, pred, robot, objective, 1.5, target=target, threshold_db=threshold)
            robot = robot + u
            mean, var = pred.predict(robot[None])
            p_hist.append(float(norm.sf((threshold - mean[0]) / np.sqrt(var[0]))))
        runs[objective] = (robot, np.array(p_hist))
    aware_p = runs["tgt"][1]
    unaware_robot, unaware_p = runs["unaware"]
    assert np.all(aware_p[2:] > 0.9), aware_p
    assert np.all(unaware_p < 0.01), unaware_p
    assert abs(np.linalg.norm(unaware_robot - target) - SENSING["r_s"]) < 0.05
    # the expected information innovation (Eq. 18) is far larger for the aware robot
    j = {
        k: float(norm.sf((threshold - pred.predict(r[None])[0][0]) / np.sqrt(pred.predict(r[None])[1][0])))
        * info_trace(r[None], target)[0]
        for k, (r, _) in runs.items()
    }
    assert j["tgt"] > 10 * j["unaware"]


def averaged_variance_refit(X: np.ndarray, c: np.ndarray, grid: np.ndarray) -> float:
    """sigma^2_{k+1,ave} by a fresh fit on the k + 1 positions (the variance does not depend on y)."""
    pred = ca.ChannelPredictor(BS, theta=THETA, alpha=ALPHA, beta=BETA)
    Xc = np.vstack([X, c])
    pred.fit(Xc, path_loss(Xc))
    return float(pred.predict(grid)[1].mean())


def test_chnl_optimal_is_the_argmin_of_the_refit_average(rng):
    ws = ca.Workspace((0.0, 40.0), (0.0, 40.0), 1.0, obstacles=[(5.0, 5.0, 15.0, 10.0)])
    belief = ca.Workspace((0.0, 40.0), (0.0, 40.0), 2.5, obstacles=ws.obstacles)
    grid = belief.grid_points()
    free_grid = grid[belief.free_mask().ravel()]
    for _ in range(3):
        X = random_free(rng, ws, 15)
        pred = ca.ChannelPredictor(BS, theta=THETA, alpha=ALPHA, beta=BETA)
        pred.fit(X, path_loss(X))
        pred.set_belief_grid(grid)
        robot = random_free(rng, ws, 1)[0]
        U = candidates(3.0, 8, 2)
        Q = robot + U
        ok = ws.is_free(Q)
        after = np.array(
            [averaged_variance_refit(X, q, free_grid) if f else np.inf for q, f in zip(Q, ok, strict=True)]
        )
        u, v = ca.plan_step(ws, pred, robot, "chnl_optimal", 3.0, n_headings=8, n_radii=2, refine=False)
        np.testing.assert_allclose(u, U[np.argmin(after)], atol=1e-12)
        now = pred.predict(free_grid)[1].mean()
        np.testing.assert_allclose(v * ALPHA, now - after.min(), rtol=1e-6, atol=1e-9)


def test_chnl_optimal_beats_max_variance(rng):
    """Over 50 random configurations the optimal step leaves a lower averaged variance than Eq. 12's
    max-variance step in most cases, and never a larger one over the same candidates (refine=False);
    prints how much better and how much slower."""
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0)
    belief = ca.Workspace((0.0, 50.0), (0.0, 50.0), 50.0 / 32)
    grid = belief.grid_points()
    stats = {refine: {"better": 0, "gain": [], "extra": [], "t_opt": 0.0, "t_heur": 0.0} for refine in (False, True)}
    for _ in range(50):
        X = random_free(rng, ws, int(rng.integers(10, 60)))
        pred = ca.ChannelPredictor(BS, theta=THETA, alpha=ALPHA, beta=BETA)
        pred.fit(X, path_loss(X))
        pred.set_belief_grid(grid)
        robot = random_free(rng, ws, 1)[0]
        u_max = float(rng.uniform(2.0, 8.0))
        now = pred.predict(grid)[1].mean()
        for refine, st in stats.items():
            t0 = time.perf_counter()
            u_h, _ = ca.plan_step(ws, pred, robot, "chnl", u_max, refine=refine)
            t1 = time.perf_counter()
            u_o, _ = ca.plan_step(ws, pred, robot, "chnl_optimal", u_max, refine=refine)
            t2 = time.perf_counter()
            st["t_heur"] += t1 - t0
            st["t_opt"] += t2 - t1
            a_h = averaged_variance_refit(X, robot + u_h, grid)
            a_o = averaged_variance_refit(X, robot + u_o, grid)
            if not refine:  # the same candidates: the argmin of sigma^2_{k+1,ave} cannot lose
                assert a_o <= a_h + 1e-9
            st["better"] += a_o < a_h - 1e-9
            st["gain"].append((a_h - a_o) / a_h)
            st["extra"].append((now - a_o) / (now - a_h) - 1.0)
    for refine, st in stats.items():
        print(
            f"\nrefine={refine}: chnl_optimal better in {st['better']}/50; sigma^2_{{k+1,ave}} lower by "
            f"{100 * np.mean(st['gain']):.2f} % on average (max {100 * np.max(st['gain']):.2f} %); the one-step "
            f"decrease is larger by {100 * np.median(st['extra']):.1f} % (median), "
            f"{100 * np.mean(st['extra']):.1f} % (mean); "
            f"{st['t_opt'] / st['t_heur']:.1f}x slower per decision"
        )
        assert st["better"] > 25


def test_gamma_schedule():
    assert ca.GammaSchedule("constant", 2.0)(7) == 2.0
    e = ca.GammaSchedule("exponential", 3.0, decay=0.5)
    assert e(0) == 3.0
    assert e(3) == pytest.approx(3.0 * 0.125)
    s = ca.GammaSchedule("step", 1.0, g1=0.0, t_switch=5)
    assert [s(t) for t in (0, 4, 5, 9)] == [1.0, 1.0, 0.0, 0.0]
    for g in (ca.GammaSchedule("constant", 2.0), e, s):
        assert pickle.loads(pickle.dumps(g)) == g
        assert repr(g).startswith("GammaSchedule(")
    with pytest.raises(ValueError, match="decay"):
        ca.GammaSchedule("exponential", 1.0)
    with pytest.raises(ValueError, match="decay"):
        ca.GammaSchedule("exponential", 1.0, decay=1.5)
    with pytest.raises(ValueError, match="g0"):
        ca.GammaSchedule("step", -1.0, g1=0.0, t_switch=3)
    with pytest.raises(ValueError, match="gamma"):
        ca.GammaSchedule("constant", float("nan"))
    with pytest.raises(ValueError, match="kind"):
        ca.GammaSchedule("linear", 1.0)
    with pytest.raises(ValueError, match="t_switch"):
        ca.GammaSchedule("step", 1.0, g1=0.0, t_switch=-1)
    with pytest.raises(ValueError, match="t"):
        s(-1)


def test_bad_input_is_named(rng):
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0, obstacles=[(10.0, 10.0, 20.0, 20.0)])
    pred = make_predictor(rng, ws, 10)
    ok = dict(target=(20.0, 30.0))
    cases = [
        (dict(objective="bogus"), "objective"),
        (dict(objective="tot"), "gamma"),
        (dict(objective="tot", gamma=-1.0), "gamma"),
        (dict(objective="tgt", target=None), "target"),
        (dict(objective="tgt", target=(np.nan, 1.0)), "target"),
        (dict(objective="tgt", target=(1.0, 2.0, 3.0)), "target"),
        (dict(u_max=0.0), "u_max"),
        (dict(u_max=np.nan), "u_max"),
        (dict(n_headings=0), "n_headings"),
        (dict(n_radii=-2), "n_radii"),
        (dict(robot=(15.0, 15.0)), "robot"),
        (dict(robot=(np.inf, 1.0)), "robot"),
        (dict(robot=(1.0, 2.0, 3.0)), "robot"),
        (dict(threshold_db=np.nan), "threshold_db"),
    ]
    for change, name in cases:
        args = dict(objective="tgt", robot=(30.0, 40.0), u_max=1.0, **ok)
        args.update(change)
        with pytest.raises(ValueError, match=name):
            ca.plan_step(ws, pred, args.pop("robot"), args.pop("objective"), args.pop("u_max"), **args)
    with pytest.raises(ca.OutsideWorkspaceError):
        ca.plan_step(ws, pred, (15.0, 15.0), "chnl", 1.0)
    with pytest.raises(ValueError, match="points"):
        ca.objective_values(ws, pred, np.ones((3, 3)), "chnl")
    with pytest.raises(ca.InvalidStateError):
        ca.plan_step(ws, pred, (30.0, 40.0), "chnl_optimal", 1.0)  # no belief grid
    with pytest.raises(ca.InvalidStateError):
        ca.plan_step(ws, ca.ChannelPredictor(BS), (30.0, 40.0), "chnl", 1.0)  # not fitted


def test_at_the_base_station_is_not_admissible():
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0)
    X = np.array([[20.0, 20.0], [40.0, 35.0], [25.0, 45.0]])
    pred = ca.ChannelPredictor(BS, theta=THETA, alpha=ALPHA, beta=BETA)
    pred.fit(X, path_loss(X))
    # one candidate (heading pi/2, radius 5) lands exactly on the base station
    u, _ = ca.plan_step(ws, pred, (30.0, 25.0), "tgt", 5.0, target=(30.0, 31.0), n_headings=4, n_radii=1)
    assert np.linalg.norm(np.array([30.0, 25.0]) + u - np.asarray(BS)) > 1e-6


def test_deterministic(rng):
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 1.0)
    pred = make_predictor(rng, ws, 40, known=False)
    a = ca.plan_step(ws, pred, (10.0, 10.0), "tot", 2.0, target=(14.0, 12.0), gamma=0.5)
    b = ca.plan_step(ws, pred, (10.0, 10.0), "tot", 2.0, target=(14.0, 12.0), gamma=0.5)
    assert a[0].tobytes() == b[0].tobytes() and a[1] == b[1]


def test_planner_defaults_are_the_rust_cores_everywhere():
    # H and B are defined once (planning::HorizonConfig); the envs, baselines and train read them.
    import inspect

    from commaware.envs import TargetTrackingEnv
    from commaware.vector import TargetTrackingVectorEnv

    from baselines.policies import NONMYOPIC_DEFAULTS, make_policy
    from baselines.residual import Residual
    from train.bc import DEFAULT_EXPERT

    h, b = ca.NONMYOPIC_HORIZON, ca.NONMYOPIC_BEAM_WIDTH
    assert (h, b, ca.GREEDY_HORIZON) == (12, 16, 1)
    assert dict(NONMYOPIC_DEFAULTS) == {"horizon": h, "beam_width": b}
    assert (Residual().horizon, Residual().beam_width) == (h, b)
    assert f"horizon={h},beam_width={b}" in DEFAULT_EXPERT
    for method in (TargetTrackingEnv.planner_action, TargetTrackingVectorEnv.planner_actions):
        params = inspect.signature(method).parameters
        assert (params["horizon"].default, params["beam_width"].default) == (ca.GREEDY_HORIZON, b)
    env = TargetTrackingEnv()
    env.reset(seed=3)
    sim = env.unwrapped._sim
    # None in the binding is the greedy planner; the nonmyopic policy passes H and B.
    np.testing.assert_array_equal(sim.planner_action("tgt"), sim.planner_action("tgt", None, 1, b))
    policy = make_policy("nonmyopic", env)
    np.testing.assert_array_equal(policy.predict(None)[0], sim.planner_action("tgt", None, h, b))
    with pytest.raises(ValueError, match="horizon"):
        sim.planner_action("tgt", None, 0)
    with pytest.raises(ValueError, match="beam_width"):
        sim.planner_action("tgt", None, 3, -1)


def test_default_presets_are_the_rust_cores():
    assert {t: ca.Scenario.default_preset(t) for t in ("channel_learning", "target_tracking", "comm_aware")} == {
        "channel_learning": "paper_learning",
        "target_tracking": "paper_tracking",
        "comm_aware": "paper_tracking",
    }
    assert [preset for _, preset in ca.ENV_IDS.values()] == ["paper_learning", "paper_tracking", "paper_tracking"]
    with pytest.raises(ValueError, match="task"):
        ca.Scenario.default_preset("tracking")
