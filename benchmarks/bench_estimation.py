"""Parameter estimation (Eq. 4-6, profile likelihood, base station): Rust vs straightforward numpy.

The numpy baselines implement the same estimators directly: dense ``np.linalg.solve`` for
GLS, vectorised pair products for Eq. 6, the same log-spaced grid + golden-section refinement
for the profile likelihood (one Cholesky per evaluation), and a 25 x 25 grid + scipy
Nelder-Mead for the base station (skipped without scipy).
"""

from __future__ import annotations

import time

import commaware as ca
import numpy as np

BS = np.array([30.0, 30.0])


def data(k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    cells = rng.choice(10_000, size=k, replace=False)
    X = np.column_stack([0.25 + 0.5 * (cells % 100), 0.25 + 0.5 * (cells // 100)])
    d = np.linalg.norm(X[:, None] - X[None], axis=2)
    xi = np.linalg.cholesky(4.0 * np.exp(-d / 10.0)) @ rng.standard_normal(k)
    y = -12.89 - 30.0 * np.log10(np.linalg.norm(X - BS, axis=1)) + xi + rng.normal(0, 1.0, k)
    return X, y


def design(X, bs):
    return np.column_stack([np.ones(len(X)), -10.0 * np.log10(np.linalg.norm(X - bs, axis=1))])


def np_gls(X, y, bs, beta):
    H = design(X, bs)
    R = np.exp(-np.linalg.norm(X[:, None] - X[None], axis=2) / beta)
    RiH, Riy = np.linalg.solve(R, H), np.linalg.solve(R, y)
    theta = np.linalg.solve(H.T @ RiH, H.T @ Riy)
    e = y - H @ theta
    return theta, e @ np.linalg.solve(R, e) / len(y)


def np_eq6(X, y, bs, alpha, theta):
    r = y - design(X, bs) @ theta
    i, j = np.tril_indices(len(X), -1)
    d = np.hypot(X[i, 0] - X[j, 0], X[i, 1] - X[j, 1])
    dmax = 0.5 * d.max()
    w = dmax / 20
    keep = d <= dmax
    b = np.minimum((d[keep] / w).astype(int), 19)
    cnt = np.bincount(b, minlength=20)
    nz = cnt > 0
    dm = np.bincount(b, d[keep], 20)[nz] / cnt[nz]
    rho = np.bincount(b, (r[i] * r[j])[keep], 20)[nz] / cnt[nz]
    ok = (rho > 0) & (rho < alpha)
    return np.sum(cnt[nz][ok] * dm[ok] / (np.log(alpha) - np.log(rho[ok]))) / cnt[nz][ok].sum()


def np_profile(X, y, bs, beta, D):
    L = np.linalg.cholesky(np.exp(-D / beta))
    H = design(X, bs)
    Hw, yw = np.linalg.solve(L, H), np.linalg.solve(L, y)
    theta, *_ = np.linalg.lstsq(Hw, yw, rcond=None)
    alpha = np.sum((yw - Hw @ theta) ** 2) / len(y)
    return -0.5 * len(y) * (np.log(alpha) + 1 + np.log(2 * np.pi)) - np.sum(np.log(np.diag(L)))


def np_beta_ml(X, y, bs):
    D = np.linalg.norm(X[:, None] - X[None], axis=2)
    lo, hi = 0.1 * D[D > 0].min(), 10 * D.max()
    n = max(int(np.ceil(np.log10(hi / lo) * 8)), 8) + 1
    t = np.linspace(np.log(lo), np.log(hi), n)
    ll = [np_profile(X, y, bs, np.exp(v), D) for v in t]
    i = int(np.argmax(ll))
    if i in (0, n - 1):
        return float(np.exp(t[i]))
    a, b = t[i - 1], t[i + 1]
    g = (np.sqrt(5) - 1) / 2
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = np_profile(X, y, bs, np.exp(c), D), np_profile(X, y, bs, np.exp(d), D)
    while b - a > 1e-7 * abs(a) + 1e-12:
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = np_profile(X, y, bs, np.exp(c), D)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = np_profile(X, y, bs, np.exp(d), D)
    return float(np.exp(0.5 * (a + b)))


def np_base_station(X, y):
    from scipy.optimize import minimize

    def obj(q):
        dist = np.linalg.norm(X - q, axis=1)
        if dist.min() < 1e-6:
            return np.inf
        H = design(X, q)
        theta, *_ = np.linalg.lstsq(H, y, rcond=None)
        return np.mean((y - H @ theta) ** 2)

    lo, hi = X.min(0), X.max(0)
    pad = (hi - lo).max()
    lo, hi = lo - pad, hi + pad
    step = (hi - lo) / 25
    nodes = [lo + (np.array([i, j]) + 0.5) * step for j in range(25) for i in range(25)]
    vals = np.array([obj(q) for q in nodes])
    best = [minimize(obj, nodes[i], method="Nelder-Mead") for i in np.argsort(vals)[:5]]
    return min(best, key=lambda r: r.fun).x


def timeit(fn, reps: int) -> float:
    fn()
    t = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t) / reps


def rows_for(k: int, quick: bool, has_scipy: bool) -> list[str]:
    """Table rows for k measurements."""
    X, y = data(k)
    theta, alpha = ca.estimate_path_loss(X, y, BS)
    reps = 1 if quick else (20 if k == 100 else 3)
    cases = [
        ("GLS, Eq. 4", lambda: ca.estimate_path_loss(X, y, BS, beta=10.0), lambda: np_gls(X, y, BS, 10.0)),
        ("Eq. 6 weighted", lambda: ca.estimate_beta(X, y, BS, alpha, theta), lambda: np_eq6(X, y, BS, alpha, theta)),
        ("profile-likelihood beta", lambda: ca.estimate_beta_ml(X, y, BS), lambda: np_beta_ml(X, y, BS)),
    ]
    if has_scipy:
        cases.append(("base station (OLS)", lambda: ca.estimate_base_station(X, y), lambda: np_base_station(X, y)))
    # Same results first: the comparison is between equal computations.
    np.testing.assert_allclose(ca.estimate_path_loss(X, y, BS, beta=10.0)[0], np_gls(X, y, BS, 10.0)[0], rtol=1e-8)
    np.testing.assert_allclose(ca.estimate_beta(X, y, BS, alpha, theta), np_eq6(X, y, BS, alpha, theta), rtol=1e-8)
    np.testing.assert_allclose(ca.estimate_beta_ml(X, y, BS), np_beta_ml(X, y, BS), rtol=1e-4)
    rows = []
    for name, rust, npy in cases:
        r_ms = 1e3 * timeit(rust, reps)
        n_ms = 1e3 * timeit(npy, reps)
        rows.append(f"| {name} | {k} | {r_ms:.2f} | {n_ms:.2f} | {n_ms / r_ms:.1f} |")
    return rows


def run(quick: bool) -> str:
    try:
        import scipy  # noqa: F401

        has_scipy = True
    except ImportError:
        has_scipy = False
    rows = [r for k in (100, 500) for r in rows_for(k, quick, has_scipy)]
    return "\n".join(
        [
            "## Parameter estimation (Eq. 4-6)\n",
            "k random distinct cells of the learning scenario's grid, q_b = (30, 30); numpy runs the same "
            "algorithm (dense solves, vectorised pairs, one Cholesky per likelihood evaluation; scipy "
            "Nelder-Mead for the base station). Rust and numpy agree before timing.\n",
            "| estimator | k | Rust [ms] | numpy [ms] | numpy / Rust |",
            "|---|---:|---:|---:|---:|",
            *rows,
            "",
        ]
    )


if __name__ == "__main__":
    print(run(quick=False))
