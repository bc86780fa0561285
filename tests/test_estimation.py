"""Parameter estimation (Eq. 3-6) against brute-force numpy implementations."""

from __future__ import annotations

import commaware as ca
import numpy as np
import pytest

BS = np.array([30.0, 30.0])
THETA = np.array([-12.89, 3.0])


def positions(rng: np.random.Generator, k: int) -> np.ndarray:
    """k distinct cells of the 0.5 m grid on [0, 50]^2 (cell centres)."""
    cells = rng.choice(100 * 100, size=k, replace=False)
    return np.column_stack([0.25 + 0.5 * (cells % 100), 0.25 + 0.5 * (cells // 100)])


def design(X: np.ndarray, bs: np.ndarray) -> np.ndarray:
    return np.column_stack([np.ones(len(X)), -10.0 * np.log10(np.linalg.norm(X - bs, axis=1))])


def distances(X: np.ndarray) -> np.ndarray:
    return np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)


def simulate(rng, X, bs=BS, alpha=4.0, beta=10.0, noise_var=0.0, theta=THETA):
    """Exact shadowing at the k points (numpy Cholesky of alpha R'), plus white noise."""
    L = np.linalg.cholesky(alpha * np.exp(-distances(X) / beta))
    y = design(X, bs) @ theta + L @ rng.standard_normal(len(X))
    return y + np.sqrt(noise_var) * rng.standard_normal(len(X))


def gls_numpy(X, y, bs, R):
    """theta, alpha from the full GLS normal equations (Eq. 4), alpha = e^T R^-1 e / k."""
    H = design(X, bs)
    RiH, Riy = np.linalg.solve(R, H), np.linalg.solve(R, y)
    theta = np.linalg.solve(H.T @ RiH, H.T @ Riy)
    e = y - H @ theta
    return theta, e @ np.linalg.solve(R, e) / len(y)


def loglik_numpy(X, y, bs, R):
    """log N(y; H theta^, R) with theta^ the GLS estimate for R."""
    H = design(X, bs)
    theta = np.linalg.solve(H.T @ np.linalg.solve(R, H), H.T @ np.linalg.solve(R, y))
    e = y - H @ theta
    _, logdet = np.linalg.slogdet(R)
    return -0.5 * (logdet + e @ np.linalg.solve(R, e) + len(y) * np.log(2 * np.pi))


def concentrated_numpy(X, y, bs, beta):
    """Concentrated log-likelihood of beta without nugget: alpha = alpha^(beta) (Eq. 4)."""
    Rp = np.exp(-distances(X) / beta)
    _, alpha = gls_numpy(X, y, bs, Rp)
    return loglik_numpy(X, y, bs, alpha * Rp)


def bins_numpy(X, r, bin_width=None):
    """The documented binning rule: pairs up to half the largest distance, 20 bins by default."""
    i, j = np.tril_indices(len(X), -1)
    d = np.hypot(X[i, 0] - X[j, 0], X[i, 1] - X[j, 1])
    dmax = 0.5 * d.max()
    if bin_width is None:
        n, w = 20, dmax / 20
    else:
        w = bin_width
        n = max(1, int(np.ceil(dmax / w)))
    keep = d <= dmax
    b = np.minimum((d[keep] / w).astype(int), n - 1)
    cnt = np.bincount(b, minlength=n)
    sd = np.bincount(b, d[keep], minlength=n)
    srr = np.bincount(b, (r[i] * r[j])[keep], minlength=n)
    nz = cnt > 0
    return sd[nz] / cnt[nz], srr[nz] / cnt[nz], cnt[nz]


def eq6_numpy(X, y, bs, alpha, theta, weighted, bin_width=None):
    d, rho, tau = bins_numpy(X, y - design(X, bs) @ theta, bin_width)
    ok = (rho > 0) & (rho < alpha) & (d > 0)
    t = tau[ok] if weighted else np.ones(ok.sum())
    return np.sum(t * d[ok] / (np.log(alpha) - np.log(rho[ok]))) / t.sum()


@pytest.mark.parametrize("seed", range(5))
def test_ols_matches_lstsq(seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 50, (int(rng.integers(3, 80)), 2))
    y = rng.normal(-50, 5, len(X))
    theta, alpha = ca.estimate_path_loss(X, y, BS)
    ref, *_ = np.linalg.lstsq(design(X, BS), y, rcond=None)
    assert theta.shape == (2,) and theta.dtype == np.float64 and isinstance(alpha, float)
    np.testing.assert_allclose(theta, ref, rtol=1e-8)
    np.testing.assert_allclose(alpha, np.mean((y - design(X, BS) @ ref) ** 2), rtol=1e-8)


@pytest.mark.parametrize("seed", range(5))
def test_gls_matches_the_normal_equations(seed):
    rng = np.random.default_rng(10 + seed)
    X = positions(rng, int(rng.integers(3, 120)))
    beta = float(rng.uniform(0.5, 40))
    y = simulate(rng, X)
    theta, alpha = ca.estimate_path_loss(X, y, BS, beta=beta)
    ref_theta, ref_alpha = gls_numpy(X, y, BS, np.exp(-distances(X) / beta))
    np.testing.assert_allclose(theta, ref_theta, rtol=1e-8)
    np.testing.assert_allclose(alpha, ref_alpha, rtol=1e-8)


def test_gls_with_a_nugget_maximises_the_likelihood_over_alpha():
    scipy_optimize = pytest.importorskip("scipy.optimize")
    rng = np.random.default_rng(20)
    X = positions(rng, 70)
    beta, s = 8.0, 1.2
    y = simulate(rng, X, beta=beta, noise_var=s)
    theta, alpha = ca.estimate_path_loss(X, y, BS, beta=beta, noise_var=s)
    Rp = np.exp(-distances(X) / beta)
    eye = np.eye(len(X))
    res = scipy_optimize.minimize_scalar(
        lambda t: -loglik_numpy(X, y, BS, np.exp(t) * Rp + s * eye),
        bounds=(-10, 10),
        method="bounded",
        options={"xatol": 1e-10},
    )
    np.testing.assert_allclose(alpha, np.exp(res.x), rtol=1e-4)
    assert loglik_numpy(X, y, BS, alpha * Rp + s * eye) >= -res.fun - 1e-9
    ref_theta, _ = gls_numpy(X, y, BS, alpha * Rp + s * eye)
    np.testing.assert_allclose(theta, ref_theta, rtol=1e-8)
    np.testing.assert_allclose(ca.profile_log_likelihood(X, y, BS, beta, noise_var=s), -res.fun, rtol=1e-9)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("bin_width", [None, 1.3])
def test_empirical_correlation_and_eq6_match_numpy(seed, bin_width):
    rng = np.random.default_rng(30 + seed)
    X = rng.uniform(0, 50, (int(rng.integers(20, 150)), 2))
    y = simulate(rng, X, beta=float(rng.uniform(3, 20)), noise_var=1.0)
    theta, alpha = ca.estimate_path_loss(X, y, BS)
    d, rho, n = ca.empirical_correlation(X, y, BS, theta, bin_width=bin_width)
    rd, rrho, rn = bins_numpy(X, y - design(X, BS) @ theta, bin_width)
    np.testing.assert_array_equal(n, rn)
    np.testing.assert_allclose(d, rd, rtol=1e-10)
    np.testing.assert_allclose(rho, rrho, rtol=1e-10, atol=1e-12)
    for weighted in (False, True):
        beta = ca.estimate_beta(X, y, BS, alpha, theta, weighted=weighted, bin_width=bin_width)
        np.testing.assert_allclose(beta, eq6_numpy(X, y, BS, alpha, theta, weighted, bin_width), rtol=1e-10)
    # The contract's positional call: weighted=True by default.
    assert ca.estimate_beta(X, y, BS, alpha, theta) == ca.estimate_beta(X, y, BS, alpha, theta, weighted=True)


@pytest.mark.parametrize("seed", range(3))
def test_profile_likelihood_beta_maximises_the_numpy_likelihood(seed):
    rng = np.random.default_rng(40 + seed)
    X = positions(rng, 60)
    y = simulate(rng, X)
    beta = ca.estimate_beta_ml(X, y, BS)
    D = distances(X)
    lo, hi = 0.1 * D[D > 0].min(), 10 * D.max()
    grid = np.geomspace(lo, hi, 400)
    ll = np.array([concentrated_numpy(X, y, BS, b) for b in grid])
    step = grid[1] / grid[0]
    assert lo <= beta <= hi
    # The returned beta is at least as good as every grid point, and within one step of the best.
    assert concentrated_numpy(X, y, BS, beta) >= ll.max() - 1e-9
    assert grid[ll.argmax()] / step <= beta <= grid[ll.argmax()] * step
    for b in (beta, 2.0, 30.0):
        np.testing.assert_allclose(ca.profile_log_likelihood(X, y, BS, b), concentrated_numpy(X, y, BS, b), rtol=1e-10)


@pytest.mark.parametrize("bs", [(30.0, 30.0), (65.0, 10.0)])
def test_base_station_is_recovered(bs):
    rng = np.random.default_rng(50)
    bs = np.array(bs)
    X = positions(rng, 200)
    y = simulate(rng, X, bs=bs)
    inside = bool(np.all(bs <= 50))
    for beta in (None, 10.0):
        q, theta, alpha = ca.estimate_base_station(X, y, beta=beta)
        assert q.shape == (2,) and theta.shape == (2,)
        # Inside the sampled region the path-loss gradient pins q_b down; outside, distance and
        # K_dB trade off along the bearing and only a loose bound holds.
        assert np.linalg.norm(q - bs) < (2.0 if inside else 15.0), (q, bs, beta)
        # theta, alpha are the closed form at the returned position, which fits at least as
        # well as the true position (the search found the global optimum, not a worse one).
        t2, a2 = ca.estimate_path_loss(X, y, q, beta=beta)
        np.testing.assert_allclose(theta, t2, rtol=1e-12)
        assert alpha == pytest.approx(a2, rel=1e-12)
        assert alpha <= ca.estimate_path_loss(X, y, bs, beta=beta)[1]


def test_bad_input_names_the_argument():
    rng = np.random.default_rng(60)
    X = positions(rng, 20)
    y = simulate(rng, X)
    theta, alpha = ca.estimate_path_loss(X, y, BS)
    cases = [
        (lambda: ca.estimate_path_loss(X[:2], y[:2], BS), "X"),
        (lambda: ca.estimate_path_loss(X, y[:-1], BS), "y"),
        (lambda: ca.estimate_path_loss(X[:, :1], y, BS), "X"),
        (lambda: ca.estimate_path_loss(X, np.where(np.arange(20) == 3, np.nan, y), BS), "y"),
        (lambda: ca.estimate_path_loss(np.where(X == X[0, 0], np.inf, X), y, BS), "X"),
        (lambda: ca.estimate_path_loss(X, y, (1.0, 2.0, 3.0)), "base_station"),
        (lambda: ca.estimate_path_loss(np.vstack([BS, X[1:]]), y, BS), "X"),
        (lambda: ca.estimate_path_loss(X, y, BS, beta=0.0), "beta"),
        (lambda: ca.estimate_path_loss(X, y, BS, beta=-1.0), "beta"),
        (lambda: ca.estimate_path_loss(X, y, BS, beta=np.nan), "beta"),
        (lambda: ca.estimate_path_loss(X, y, BS, beta=5.0, noise_var=-1.0), "noise_var"),
        (lambda: ca.estimate_path_loss(X, y, BS, noise_var=1.0), "noise_var"),
        (lambda: ca.estimate_path_loss(np.vstack([X[:1], X[:-1]]), y, BS, beta=5.0), "X"),
        (lambda: ca.estimate_beta(X, y, BS, 0.0, theta), "alpha"),
        (lambda: ca.estimate_beta(X, y, BS, -2.0, theta), "alpha"),
        (lambda: ca.estimate_beta(X, y, BS, alpha, [np.nan, 3.0]), "theta"),
        (lambda: ca.estimate_beta(X, y, BS, alpha, [1.0]), "theta"),
        (lambda: ca.estimate_beta(X, y, BS, alpha, theta, bin_width=0.0), "bin_width"),
        (lambda: ca.estimate_beta(X, y, BS, alpha, theta, bin_width=1e-12), "bin_width"),
        (lambda: ca.estimate_beta_ml(X, y, BS, noise_var=np.inf), "noise_var"),
        (lambda: ca.estimate_beta_ml(X[:2], y[:2], BS), "X"),
        (lambda: ca.estimate_base_station(X, y, beta=0.0), "beta"),
        (lambda: ca.estimate_base_station(X, y, bounds=[[10, 10], [0, 20]]), "bounds"),
        (lambda: ca.estimate_base_station(X, y, initial=[1e6, 0.0]), "initial"),
    ]
    for call, name in cases:
        with pytest.raises(ca.InvalidParameterError, match=name):
            call()
    # All positions at one distance from the base station: H is singular.
    t = np.linspace(0, 6, 8)
    circle = BS + 5.0 * np.column_stack([np.cos(t), np.sin(t)])
    with pytest.raises(ValueError, match="same distance"):
        ca.estimate_path_loss(circle, rng.normal(-30, 1, 8), BS)
    # Eq. 6 with alpha below every rho~: no distance bin qualifies.
    with pytest.raises(ca.InvalidStateError, match="no distance bin"):
        ca.estimate_beta(X, y, BS, 1e-9, theta)


def test_results_are_deterministic():
    rng = np.random.default_rng(70)
    X = positions(rng, 50)
    y = simulate(rng, X, noise_var=0.5)
    assert ca.estimate_beta_ml(X, y, BS, noise_var=0.5) == ca.estimate_beta_ml(X, y, BS, noise_var=0.5)
    a, b = ca.estimate_base_station(X, y), ca.estimate_base_station(X, y)
    np.testing.assert_array_equal(a[0], b[0])
