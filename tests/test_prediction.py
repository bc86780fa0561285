"""ChannelPredictor (Eq. 7, 10, 11) against a brute-force numpy implementation of the equations."""

from __future__ import annotations

import math

import commaware as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq
from scipy.special import ndtr

BS = (30.0, 30.0)


# ---- the brute-force reference: dense matrices, full solves, nothing incremental ----
def regressor(X: np.ndarray) -> np.ndarray:
    """H: rows h(q) = [1, -10 log10 ||q - q_b||]."""
    d = np.linalg.norm(np.asarray(X, float) - np.asarray(BS), axis=1)
    return np.column_stack([np.ones(len(d)), -10.0 * np.log10(d)])


def corr(A: np.ndarray, B: np.ndarray, beta: float) -> np.ndarray:
    """R'(a, b) = exp(-||a - b|| / beta)."""
    return np.exp(-np.linalg.norm(A[:, None, :] - B[None, :, :], axis=2) / beta)


def gls(X, y, beta, ratio, theta=None):
    """theta (Eq. 4, GLS with R' + ratio I) unless given, and (1/k) r^T (R' + ratio I)^-1 r."""
    Rp = corr(X, X, beta) + ratio * np.eye(len(X))
    H = regressor(X)
    if theta is None:
        theta = np.linalg.solve(H.T @ np.linalg.solve(Rp, H), H.T @ np.linalg.solve(Rp, y))
    r = y - H @ theta
    return np.asarray(theta, float), float(r @ np.linalg.solve(Rp, r)) / len(X)


def ml_alpha(X, y, beta, noise):
    """Exact ML alpha of R = alpha R' + noise I with theta profiled out by GLS, searched where
    estimation.gls documents it: [1e-8, 1e4] x the OLS residual variance (a best point at an end
    returns that end). Dense log grid of the likelihood, then the root of the score
    d loglik / d alpha = (1/2) [s^T R' s - tr(R^-1 R')], s = R^-1 r (envelope theorem)."""
    Rp, H = corr(X, X, beta), regressor(X)
    r_ols = y - H @ np.linalg.lstsq(H, y, rcond=None)[0]
    lo, hi = math.log(1e-8 * (r_ols @ r_ols) / len(X)), math.log(1e4 * (r_ols @ r_ols) / len(X))

    def parts(u):
        R = math.exp(u) * Rp + noise * np.eye(len(X))
        Ri = np.linalg.inv(R)
        theta = np.linalg.solve(H.T @ Ri @ H, H.T @ Ri @ y)
        s = Ri @ (y - H @ theta)
        loglik = -0.5 * (np.linalg.slogdet(R)[1] + s @ R @ s)
        return loglik, s @ Rp @ s - np.trace(Ri @ Rp)

    grid = np.linspace(lo, hi, 200)
    ll = [parts(u)[0] for u in grid]
    i = int(np.argmax(ll))
    if i in (0, len(grid) - 1):
        return math.exp(grid[i])
    return math.exp(brentq(lambda u: parts(u)[1], grid[i - 1], grid[i + 1], xtol=1e-13, rtol=1e-14))


def reference_params(X, y, beta, noise, theta=None, alpha=None):
    """theta and alpha as the predictor defines them at a fit: alpha given; Eq. 4 (closed form)
    without a nugget; with a nugget the exact ML alpha (theta estimated) or the root of
    alpha = (1/k) r^T (R' + noise/alpha I)^-1 r (theta given), each found here independently."""
    if alpha is not None:
        return gls(X, y, beta, noise / alpha, theta)[0], alpha
    if noise == 0.0:
        return gls(X, y, beta, 0.0, theta)
    if theta is None:
        a = ml_alpha(X, y, beta, noise)
        return gls(X, y, beta, noise / a, None)[0], a
    f = lambda u: math.log(gls(X, y, beta, noise / math.exp(u), theta)[1]) - u  # noqa: E731
    u = brentq(f, math.log(noise) - 30.0, math.log(noise) + 30.0, xtol=1e-14, rtol=1e-14)
    return gls(X, y, beta, noise / math.exp(u), theta)[0], math.exp(u)


def brute_predict(X, y, Q, beta, noise, theta, alpha, estimated):
    """Eq. 7 mean and Eq. 11 (theta given) / Eq. 10 (theta estimated) variance, R = alpha R' + noise I."""
    X, Q = np.asarray(X, float), np.asarray(Q, float)
    R = alpha * corr(X, X, beta) + noise * np.eye(len(X))
    H, h = regressor(X), regressor(Q)
    phi = alpha * corr(X, Q, beta)  # (k, m)
    Rinv_phi = np.linalg.solve(R, phi)
    mean = h @ theta + phi.T @ np.linalg.solve(R, y - H @ theta)
    var = alpha - np.einsum("km,km->m", phi, Rinv_phi)
    if estimated:
        g = h.T - H.T @ Rinv_phi  # (2, m)
        P = np.linalg.inv(H.T @ np.linalg.solve(R, H))
        var = var + np.einsum("im,ij,jm->m", g, P, g)
    return mean, var


def sample(seed: int, k: int, lo: float = 0.0, hi: float = 20.0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(lo, hi, (k, 2))
    y = regressor(X) @ np.array([-12.89, 3.0]) + rng.normal(0.0, 2.0, k)
    return X, y


CONFIGS = [
    dict(theta=theta, alpha=alpha, noise_var=noise)
    for theta in (None, (-12.0, 2.8))
    for alpha in (None, 4.0)
    for noise in (0.0, 0.5)
]


def make(cfg, beta=7.0):
    return ca.ChannelPredictor(BS, theta=cfg["theta"], alpha=cfg["alpha"], beta=beta, noise_var=cfg["noise_var"])


def check_against_brute(pred, X, y, Q, cfg, beta, rtol=1e-8):
    theta = None if cfg["theta"] is None else np.asarray(cfg["theta"])
    th, al = reference_params(X, y, beta, cfg["noise_var"], theta, cfg["alpha"])
    if cfg["alpha"] is None and cfg["noise_var"] > 0 and theta is None:
        # The ML alpha comes from an optimiser (estimation.gls, Brent on log alpha, tol 1e-7):
        # compare it at that tolerance, then everything else given the predictor's alpha.
        np.testing.assert_allclose(pred.alpha_, al, rtol=1e-6)
        al = pred.alpha_
        th = gls(X, y, beta, cfg["noise_var"] / al)[0]
    np.testing.assert_allclose(pred.theta_, th, rtol=rtol)
    np.testing.assert_allclose(pred.alpha_, al, rtol=rtol)
    mean, var = pred.predict(Q)
    bm, bv = brute_predict(X, y, Q, beta, cfg["noise_var"], th, al, cfg["theta"] is None)
    np.testing.assert_allclose(mean, bm, rtol=rtol)
    np.testing.assert_allclose(var, bv, rtol=rtol, atol=1e-10 * al)
    assert np.all(var >= 0.0)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_predict_matches_eq_7_10_11(cfg):
    X, y = sample(1, 30)
    Q = np.random.default_rng(2).uniform(-5.0, 25.0, (50, 2))
    pred = make(cfg)
    pred.fit(X, y)
    assert pred.n_measurements == 30 and pred.beta_ == 7.0
    assert pred.theta_.shape == (2,) and pred.theta_.dtype == np.float64
    check_against_brute(pred, X, y, Q, cfg, 7.0)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_k_adds_equal_one_batch_fit(cfg):
    X, y = sample(3, 60)
    ws = ca.Workspace(x=(0.0, 20.0), y=(0.0, 20.0), resolution=20.0 / 16)
    inc, batch = make(cfg), make(cfg)
    inc.set_belief_grid(ws)
    inc.fit(X[:10], y[:10])
    for i in range(10, 60):
        inc.add(X[i], y[i])
    if cfg["alpha"] is None and cfg["noise_var"] > 0:
        inc.refit()  # the alpha inside the nugget is held between refits (documented)
    batch.fit(X, y)
    batch.set_belief_grid(ws)
    assert inc.n_measurements == batch.n_measurements == 60
    np.testing.assert_allclose(inc.theta_, batch.theta_, rtol=1e-9)
    np.testing.assert_allclose(inc.alpha_, batch.alpha_, rtol=1e-9)
    Q = ws.grid_points()
    for a, b in zip(inc.predict(Q), batch.predict(Q), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    for a, b in zip(inc.belief_maps(), batch.belief_maps(), strict=True):
        assert a.shape == ws.shape
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    check_against_brute(inc, X, y, Q, cfg, 7.0)


def test_reserve_changes_memory_not_results():
    X, y = sample(4, 80)
    ws = ca.Workspace(x=(0.0, 20.0), y=(0.0, 20.0), resolution=20.0 / 16)
    plain, reserved = make(CONFIGS[0]), make(CONFIGS[0])
    for p in (plain, reserved):
        p.set_belief_grid(ws)
        p.fit(X[:10], y[:10])
    reserved.reserve(100)
    reserved.reserve(3)  # never shrinks below what is reserved
    for i in range(10, 80):  # plain grows its capacity on the way (twice)
        plain.add(X[i], y[i])
        reserved.add(X[i], y[i])
    for a, b in zip(plain.belief_maps(), reserved.belief_maps(), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises((TypeError, OverflowError)):
        reserved.reserve(-1)


@pytest.mark.parametrize("theta", [None, (-12.0, 2.8)])
def test_adds_between_refits_hold_the_nugget_alpha(theta):
    cfg = dict(theta=theta, alpha=None, noise_var=0.5)
    X, y = sample(4, 40)
    pred = make(cfg)
    pred.fit(X[:20], y[:20])
    held = pred.alpha_
    for i in range(20, 40):
        pred.add(X[i], y[i])
    assert pred.alpha_ == held
    # Exact for R = held R' + noise I; a GLS theta still follows every measurement.
    check_against_brute(pred, X, y, X[:5] + 0.3, dict(theta=theta, alpha=held, noise_var=0.5), 7.0)


def test_belief_maps_for_points_and_workspace():
    X, y = sample(5, 25)
    pred = make(CONFIGS[0])
    pred.fit(X, y)
    ws = ca.Workspace(x=(0.0, 20.0), y=(0.0, 10.0), resolution=0.625)
    pred.set_belief_grid(ws)
    mean, var = pred.belief_maps()
    assert mean.shape == var.shape == ws.shape == (16, 32)
    pm, pv = pred.predict(ws.grid_points())
    np.testing.assert_allclose(mean.ravel(), pm, rtol=1e-10)
    np.testing.assert_allclose(var.ravel(), pv, rtol=1e-9, atol=1e-12)
    pred.set_belief_grid(ws.grid_points()[:7])
    mean, var = pred.belief_maps()
    assert mean.shape == (7,)
    np.testing.assert_allclose(pred.averaged_variance(), var.mean(), rtol=1e-12)


@pytest.mark.parametrize("cfg", CONFIGS)
def test_averaged_variance_after_equals_brute_force_after_really_adding(cfg):
    X, y = sample(6, 20)
    obstacles = [(5.0, 5.0, 9.0, 12.0)]
    ws = ca.Workspace(x=(0.0, 20.0), y=(0.0, 20.0), resolution=1.25, obstacles=obstacles)
    pred = make(cfg)
    pred.fit(X, y)
    pred.set_belief_grid(ws)
    free = ws.free_mask().ravel()
    theta = None if cfg["theta"] is None else np.asarray(cfg["theta"])
    th, al = reference_params(X, y, 7.0, cfg["noise_var"], theta, cfg["alpha"])
    C = np.array([[3.0, 17.0], [12.2, 8.1], X[0] + [0.2, 0.0], [40.0, 2.0]])
    got = pred.averaged_variance_after(C)
    for c, g in zip(C, got, strict=True):
        X1 = np.vstack([X, c])
        y1 = np.append(y, 0.0)  # the value does not enter the variance
        _, v = brute_predict(X1, y1, ws.grid_points(), 7.0, cfg["noise_var"], th, al, cfg["theta"] is None)
        np.testing.assert_allclose(g, v[free].mean(), rtol=1e-8)
    # The default mask of a Workspace grid is its free space; an explicit mask overrides it.
    _, v0 = brute_predict(X, y, ws.grid_points(), 7.0, cfg["noise_var"], th, al, cfg["theta"] is None)
    np.testing.assert_allclose(pred.averaged_variance(), v0[free].mean(), rtol=1e-8)
    everything = np.ones(ws.shape, bool)
    np.testing.assert_allclose(pred.averaged_variance(everything), v0.mean(), rtol=1e-8)
    # And the predictor itself agrees after really adding c (alpha held: rescale to the old alpha).
    if cfg["alpha"] is None and cfg["noise_var"] > 0:
        return  # a fresh fit would re-estimate the alpha inside the nugget
    for c, g in zip(C, got, strict=True):
        q = make(cfg)
        q.fit(np.vstack([X, c]), np.append(y, -45.0))
        q.set_belief_grid(ws)
        np.testing.assert_allclose(g, q.averaged_variance() * pred.alpha_ / q.alpha_, rtol=1e-9)


def test_connection_probability_is_q_of_standardised_threshold():
    X, y = sample(7, 25)
    pred = make(CONFIGS[0])
    pred.fit(X, y)
    Q = np.random.default_rng(8).uniform(0.0, 20.0, (40, 2))
    mean, var = pred.predict(Q)
    for T in (-60.0, -50.0, -40.0):
        p = pred.connection_probability(Q, T)
        np.testing.assert_allclose(p, ndtr((mean - T) / np.sqrt(var)), rtol=1e-12, atol=1e-300)
    # std = 0 at a sample (no nugget): a step function of the threshold.
    _, v = pred.predict(X[:1])
    if v[0] == 0.0:
        assert pred.connection_probability(X[:1], y[0] - 1e-6)[0] == 1.0
        assert pred.connection_probability(X[:1], y[0] + 1e-6)[0] == 0.0


def test_zero_nugget_interpolates_and_nugget_does_not():
    X, y = sample(9, 30)
    pred = make(dict(theta=None, alpha=None, noise_var=0.0))
    pred.fit(X, y)
    mean, var = pred.predict(X)
    np.testing.assert_allclose(mean, y, rtol=1e-9)
    assert np.all(var <= 1e-9 * pred.alpha_)
    pred = make(dict(theta=None, alpha=4.0, noise_var=1.0))
    pred.fit(X, y)
    _, var = pred.predict(X)
    assert np.all(var > 0.05)


# ---- robustness ----
def test_duplicates_are_an_error_without_nugget_and_leave_the_predictor_unchanged():
    X, y = sample(10, 10)
    Xd, yd = np.vstack([X, X[3]]), np.append(y, y[3] + 0.5)
    pred = make(CONFIGS[0])
    with pytest.raises(ca.CommawareError, match=r"X.*duplicate"):
        pred.fit(Xd, yd)
    assert pred.n_measurements == 0
    pred.fit(X, y)
    pred.set_belief_grid(X + 0.5)
    before = (pred.predict(X + 1.0), pred.belief_maps(), pred.theta_, pred.alpha_)
    with pytest.raises(ValueError, match=r"x.*duplicate"):
        pred.add(X[3], 0.0)
    with pytest.raises(ValueError, match="x"):
        pred.add(np.array(BS), 0.0)
    after = (pred.predict(X + 1.0), pred.belief_maps(), pred.theta_, pred.alpha_)
    assert pred.n_measurements == 10
    for a, b in zip(before[:2], after[:2], strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(before[2], after[2])
    assert before[3] == after[3]
    # A nugget makes duplicates admissible.
    pred = make(dict(theta=None, alpha=None, noise_var=0.5))
    pred.fit(Xd, yd)
    check_against_brute(pred, Xd, yd, X + 1.0, dict(theta=None, alpha=None, noise_var=0.5), 7.0)


def test_too_few_measurements():
    pred = make(dict(theta=None, alpha=4.0, noise_var=0.0))
    with pytest.raises(ValueError, match="distinct distances"):
        pred.fit([[1.0, 1.0]], [-40.0])
    with pytest.raises(ValueError, match="distinct distances"):
        pred.fit([[30.0, 20.0], [20.0, 30.0]], [-40.0, -41.0])  # same distance to the base station
    pred = make(dict(theta=None, alpha=None, noise_var=0.0))
    with pytest.raises(ValueError, match="alpha cannot be estimated"):
        pred.fit([[1.0, 1.0], [5.0, 1.0]], [-40.0, -41.0])
    # k = 1 is fine once theta is given.
    pred = make(dict(theta=(-12.0, 2.8), alpha=None, noise_var=0.0))
    pred.fit([[1.0, 1.0]], [-40.0])
    check_against_brute(
        pred,
        np.array([[1.0, 1.0]]),
        np.array([-40.0]),
        [[2.0, 3.0]],
        dict(theta=(-12.0, 2.8), alpha=None, noise_var=0.0),
        7.0,
    )


@pytest.mark.parametrize("beta", [1e-3, 1e6])
@pytest.mark.parametrize("cfg", CONFIGS)
def test_extreme_beta(beta, cfg):
    X, y = sample(11, 30)
    pred = make(cfg, beta=beta)
    pred.fit(X, y)
    pred.set_belief_grid(ca.Workspace(x=(0.0, 20.0), y=(0.0, 20.0), resolution=2.5))
    Q = np.random.default_rng(12).uniform(0.0, 20.0, (20, 2))
    mean, var = pred.predict(Q)
    maps = pred.belief_maps()
    assert all(np.all(np.isfinite(a)) for a in (mean, var, *maps))
    assert np.all(var >= 0.0) and np.all(maps[1] >= 0.0)
    assert np.all(np.isfinite(pred.averaged_variance_after(Q[:3])))
    # Still the same equations, up to the conditioning of R' (~beta / spacing for beta = 1e6).
    check_against_brute(pred, X, y, Q, cfg, beta, rtol=1e-8 if beta < 1 else 1e-5)


def test_bad_input_names_the_argument():
    X, y = sample(13, 10)
    for kwargs, name in [
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=-1.0), "alpha"),
        (dict(beta=0.0), "beta"),
        (dict(beta=float("nan")), "beta"),
        (dict(noise_var=-0.1), "noise_var"),
        (dict(theta=(1.0, 2.0, 3.0)), "theta"),
        (dict(theta=(1.0, float("inf"))), "theta"),
    ]:
        with pytest.raises(ca.InvalidParameterError, match=name):
            ca.ChannelPredictor(BS, **kwargs)
    with pytest.raises(ValueError, match="base_station"):
        ca.ChannelPredictor((float("nan"), 0.0))
    pred = ca.ChannelPredictor(BS, beta=7.0)
    with pytest.raises(ca.InvalidStateError):
        pred.predict(X)
    with pytest.raises(ca.InvalidStateError):
        _ = pred.theta_
    with pytest.raises(ca.InvalidStateError):
        pred.refit()
    with pytest.raises(ca.InvalidStateError):
        pred.averaged_variance()
    for args, name in [
        ((X[:, :1], y), "X"),
        ((X, y[:-1]), "y"),
        ((np.where(np.eye(10, 2) > 0, np.nan, X), y), "X"),
        ((X, np.append(y[:-1], np.inf)), "y"),
        ((np.vstack([X[:-1], BS]), y), "X"),
        ((np.empty((0, 2)), np.empty(0)), "X"),
    ]:
        with pytest.raises(ValueError, match=name):
            pred.fit(*args)
    pred.fit(X, y)
    with pytest.raises(ValueError, match="Q"):
        pred.predict(np.ones((3, 3)))
    with pytest.raises(ValueError, match="Q"):
        pred.predict([BS])
    with pytest.raises(ValueError, match="x"):
        pred.add([1.0, 2.0, 3.0], -40.0)
    with pytest.raises(ValueError, match="y_i"):
        pred.add([1.0, 2.0], float("nan"))
    with pytest.raises(ValueError, match="threshold_db"):
        pred.connection_probability(X, float("nan"))
    with pytest.raises(ca.InvalidStateError):
        pred.belief_maps()  # no grid yet
    with pytest.raises(ValueError, match="grid"):
        pred.set_belief_grid("not a grid")
    with pytest.raises(ValueError, match="points"):
        pred.set_belief_grid([BS])
    pred.set_belief_grid(X + 0.5)
    with pytest.raises(ValueError, match="mask"):
        pred.averaged_variance(np.ones(3, bool))
    with pytest.raises(ValueError, match="mask"):
        pred.averaged_variance(np.zeros(10, bool))
    with pytest.raises(ValueError, match="points"):
        pred.averaged_variance_after([[np.nan, 1.0]])


# ---- random configurations ----
def nugget_alpha_exists(X, y, theta, noise):
    """With a nugget, alpha = g(alpha) has a root iff |r_ols|^2 / (k noise) > 1: g(alpha) / alpha
    decreases in alpha from that limit at alpha -> 0 to 0 at alpha -> inf."""
    H = regressor(X)
    r = y - H @ (np.linalg.lstsq(H, y, rcond=None)[0] if theta is None else np.asarray(theta))
    return r @ r / (len(X) * noise) > 1.0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    k=st.integers(3, 25),
    beta=st.floats(0.5, 50.0),
    noise=st.one_of(st.just(0.0), st.floats(0.01, 2.0)),
    theta_given=st.booleans(),
    alpha_given=st.booleans(),
    n_add=st.integers(0, 10),
)
def test_random_configurations(seed, k, beta, noise, theta_given, alpha_given, n_add):
    X, y = sample(seed, k + n_add)
    d = np.linalg.norm(X[:, None] - X[None], axis=2) + np.eye(len(X)) * 1e9
    assume(d.min() > 0.2)  # well-posed systems: the reference solves them densely
    cfg = dict(theta=(-12.0, 2.8) if theta_given else None, alpha=3.0 if alpha_given else None, noise_var=noise)
    pred = make(cfg, beta=beta)
    if (
        cfg["alpha"] is None
        and noise > 0
        and theta_given
        and not nugget_alpha_exists(X[:k], y[:k], cfg["theta"], noise)
    ):
        with pytest.raises(ValueError, match="noise_var"):
            pred.fit(X[:k], y[:k])
        return
    pred.fit(X[:k], y[:k])
    for i in range(k, k + n_add):
        pred.add(X[i], y[i])
    if cfg["alpha"] is None and noise > 0:
        if theta_given and not nugget_alpha_exists(X, y, cfg["theta"], noise):
            with pytest.raises(ValueError, match="noise_var"):
                pred.refit()
            return
        pred.refit()
    Q = np.random.default_rng(seed + 1).uniform(-2.0, 22.0, (10, 2))
    check_against_brute(pred, X, y, Q, cfg, beta, rtol=1e-7)


@pytest.mark.parametrize("noise", [0.0, 0.5])
def test_estimated_beta_is_the_profile_likelihood_estimate_held_until_refit(noise):
    X, y = sample(14, 45)
    pred = ca.ChannelPredictor(BS, noise_var=noise)
    pred.fit(X[:40], y[:40])
    beta = ca.estimate_beta_ml(X[:40], y[:40], BS, noise_var=noise)
    assert pred.beta_ == beta
    cfg = dict(theta=None, alpha=None, noise_var=noise)
    check_against_brute(pred, X[:40], y[:40], X[:5] + 0.4, cfg, beta)
    for i in range(40, 45):
        pred.add(X[i], y[i])
    assert pred.beta_ == beta
    pred.refit()
    assert pred.beta_ == ca.estimate_beta_ml(X, y, BS, noise_var=noise)
    check_against_brute(pred, X, y, X[:5] + 0.4, cfg, pred.beta_)
