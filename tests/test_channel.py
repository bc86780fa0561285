"""The channel simulator (Eq. 1-2, the Rician pdf of Sec. III-A) against independent numpy/scipy code.

Monte-Carlo checks use 5 standard errors, each estimated from i.i.d. replicates (one statistic
per independently seeded field).
"""

from __future__ import annotations

import pickle

import commaware as ca
import numpy as np
import pytest
from scipy import integrate, special

DB = 10.0 / np.log(10.0)  # dB per neper of power
Z_TOL = 5.0


def rician_pdf(y: np.ndarray | float, k: float) -> np.ndarray | float:
    """Unit-mean Rician power density with the corrected Bessel argument 2 sqrt(K (K + 1) y).

    The paper prints I0(2 sqrt(y) K (K + 1)); that is a typo (it does not integrate to one).
    """
    z = 2.0 * np.sqrt(k * (k + 1.0) * y)
    return (1.0 + k) * np.exp(-k - (1.0 + k) * y + z) * special.i0e(z)


def nakagami_pdf(y: np.ndarray | float, m: float) -> np.ndarray | float:
    """Gamma(m, 1/m) density of the Nakagami-m power."""
    return np.exp(m * np.log(m) + (m - 1.0) * np.log(y) - m * y - special.gammaln(m))


def quad_ln(pdf, g) -> float:
    """int g(y) pdf(y) dy, integrated in t = ln y (smooth, no endpoint singularity)."""
    value, _ = integrate.quad(lambda t: g(np.exp(t)) * pdf(np.exp(t)) * np.exp(t), -150.0, 8.0, limit=500, points=[0])
    return value


def db_moments(pdf) -> tuple[float, float, float, float]:
    mass = quad_ln(pdf, lambda y: 1.0)
    mean = quad_ln(pdf, lambda y: y)
    db_mean = quad_ln(pdf, lambda y: 10.0 * np.log10(y))
    db_var = quad_ln(pdf, lambda y: (10.0 * np.log10(y) - db_mean) ** 2)
    return mass, mean, db_mean, db_var


# ---- multipath statistics ----


@pytest.mark.parametrize("k", [0.0, 0.5, 5.0, 20.0])
def test_rician_pdf_and_db_moments(k: float) -> None:
    mass, mean, db_mean, db_var = db_moments(lambda y: rician_pdf(y, k))
    p = ca.ChannelParams(fading="rician", rician_k=k)
    assert mass == pytest.approx(1.0, rel=1e-8)
    assert mean == pytest.approx(1.0, rel=1e-8)
    assert p.multipath_db_mean == pytest.approx(db_mean, abs=1e-8)
    assert p.multipath_db_var == pytest.approx(db_var, rel=1e-7)


def test_rician_closed_form_mean() -> None:
    for k in [0.0, 0.2, 3.0, 50.0]:
        want = -DB * np.euler_gamma if k == 0 else DB * (np.log(k / (k + 1)) + special.exp1(k))
        assert ca.ChannelParams(rician_k=k).multipath_db_mean == pytest.approx(want, rel=1e-12)


def test_paper_rician_pdf_typo_is_not_a_density() -> None:
    k = 5.0

    def typo(y: float) -> float:
        return (1.0 + k) * np.exp(-k - (1.0 + k) * y) * special.i0(2.0 * np.sqrt(y) * k * (k + 1.0))

    mass, _ = integrate.quad(typo, 0.0, 50.0, limit=200)
    assert mass > 1e3


@pytest.mark.parametrize("m", [0.5, 1.0, 3.0])
def test_nakagami_pdf_and_db_moments(m: float) -> None:
    mass, mean, db_mean, db_var = db_moments(lambda y: nakagami_pdf(y, m))
    p = ca.ChannelParams(fading="nakagami", nakagami_m=m)
    assert mass == pytest.approx(1.0, rel=1e-8)
    assert mean == pytest.approx(1.0, rel=1e-8)
    assert p.multipath_db_mean == pytest.approx(db_mean, abs=1e-8)
    assert p.multipath_db_mean == pytest.approx(DB * (special.digamma(m) - np.log(m)), rel=1e-12)
    assert p.multipath_db_var == pytest.approx(db_var, rel=1e-7)
    assert p.multipath_db_var == pytest.approx(DB**2 * special.polygamma(1, m), rel=1e-12)


def test_no_fading_has_no_multipath() -> None:
    p = ca.ChannelParams(fading="none")
    assert p.multipath_db_mean == 0.0 and p.multipath_db_var == 0.0
    ws = ca.Workspace(x=(0.0, 5.0), y=(0.0, 5.0), resolution=0.5)
    assert np.all(ca.simulate_channel(ws, (10.0, 10.0), p, seed=1).multipath_db == 0.0)


def test_simulated_multipath_matches_its_moments() -> None:
    ws = ca.Workspace(x=(0.0, 50.0), y=(0.0, 50.0), resolution=0.25)  # 40 000 i.i.d. cells per map
    p = ca.ChannelParams(fading="rician", rician_k=2.0)
    om = np.concatenate([ca.simulate_channel(ws, (30.0, 30.0), p, seed=s).multipath_db.ravel() for s in range(5)])
    se = om.std() / np.sqrt(om.size)
    assert abs(om.mean()) <= Z_TOL * se
    sq = om**2
    assert abs(sq.mean() - p.multipath_db_var) <= Z_TOL * sq.std() / np.sqrt(sq.size)


# ---- shadowing statistics (Eq. 2) ----


def brute_force_covariance(ws: ca.Workspace, alpha: float, beta: float) -> np.ndarray:
    pts = ws.grid_points()
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    return alpha * np.exp(-d / beta)


def shadowing_fields(ws: ca.Workspace, p: ca.ChannelParams, n: int) -> np.ndarray:
    return np.stack([ca.simulate_channel(ws, (40.0, 40.0), p, seed=s).shadowing_db for s in range(n)])


@pytest.mark.parametrize(("x1", "beta"), [(6.0, 3.0), (5.0, 8.0)])  # extent larger / smaller than beta
def test_shadowing_covariance_matches_eq2(x1: float, beta: float) -> None:
    ws = ca.Workspace(x=(0.0, x1), y=(0.0, 5.0), resolution=0.5)
    alpha = 2.0
    p = ca.ChannelParams(alpha=alpha, beta=beta, fading="none")
    f = shadowing_fields(ws, p, 1500)  # (n, ny, nx)
    res = ws.resolution
    for lx, ly in [(0, 0), (1, 0), (0, 1), (1, 1), (3, 2), (5, 0), (0, 6)]:
        prod = f[:, : f.shape[1] - ly, : f.shape[2] - lx] * f[:, ly:, lx:]
        per_field = prod.mean(axis=(1, 2))
        m, se = per_field.mean(), per_field.std(ddof=1) / np.sqrt(per_field.size)
        want = alpha * np.exp(-np.hypot(lx * res, ly * res) / beta)
        assert abs(m - want) <= Z_TOL * se, (lx, ly, m, want, se)
    # Whitening by numpy's Cholesky of the brute-force N x N covariance gives white noise.
    chol = np.linalg.cholesky(brute_force_covariance(ws, alpha, beta))
    z = np.linalg.solve(chol, f.reshape(f.shape[0], -1).T).T
    ms = (z**2).mean(axis=1)
    assert abs(ms.mean() - 1.0) <= Z_TOL * ms.std(ddof=1) / np.sqrt(ms.size)
    nb = (z[:, 1:] * z[:, :-1]).mean(axis=1)
    assert abs(nb.mean()) <= Z_TOL * nb.std(ddof=1) / np.sqrt(nb.size)


# ---- path loss (Eq. 1) and the map ----


def test_path_loss_matches_numpy() -> None:
    ws = ca.Workspace(x=(0.0, 20.0), y=(0.0, 10.0), resolution=0.5)
    p = ca.ChannelParams(k_db=-12.89, n_pl=3.0, alpha=4.0, beta=10.0, fading="rician", rician_k=5.0)
    bs = (30.0, 30.0)
    truth = ca.simulate_channel(ws, base_station=bs, params=p, seed=0)
    pts = ws.grid_points()
    d = np.hypot(pts[:, 0] - bs[0], pts[:, 1] - bs[1])
    want = (p.k_db - 10.0 * p.n_pl * np.log10(d)).reshape(ws.shape)
    np.testing.assert_allclose(truth.path_loss_db, want, rtol=1e-13)
    assert truth.snr_db.shape == ws.shape and truth.snr_db.dtype == np.float64
    assert np.array_equal(truth.snr_db, truth.path_loss_db + truth.shadowing_db + truth.multipath_db)
    assert truth.base_station == bs
    assert truth.workspace == ws


def test_path_loss_distance_floor_is_half_a_cell() -> None:
    ws = ca.Workspace(x=(0.0, 4.0), y=(0.0, 4.0), resolution=1.0)
    p = ca.ChannelParams(fading="none")
    bs = (1.5, 2.5)  # the centre of cell (row 2, col 1)
    pl = ca.simulate_channel(ws, bs, p).path_loss_db
    pts = ws.grid_points()
    d = np.maximum(np.hypot(pts[:, 0] - bs[0], pts[:, 1] - bs[1]), 0.5)
    np.testing.assert_allclose(pl, (p.k_db - 10.0 * p.n_pl * np.log10(d)).reshape(ws.shape), rtol=1e-13)


def test_at_is_the_containing_cell() -> None:
    ws = ca.Workspace(x=(-5.0, 5.0), y=(0.0, 4.0), resolution=0.5)
    truth = ca.simulate_channel(ws, (20.0, 20.0), seed=3)
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-5.0, 5.0, 200), rng.uniform(0.0, 4.0, 200)])
    col = np.minimum(((q[:, 0] + 5.0) / 0.5).astype(int), ws.shape[1] - 1)
    row = np.minimum((q[:, 1] / 0.5).astype(int), ws.shape[0] - 1)
    assert np.array_equal(truth.at(q), truth.snr_db[row, col])
    assert truth.at(np.empty((0, 2))).shape == (0,)


def test_same_seed_same_map_other_seed_other_map() -> None:
    ws = ca.Workspace(x=(0.0, 10.0), y=(0.0, 10.0), resolution=0.5)
    p = ca.ChannelParams()
    a = ca.simulate_channel(ws, (30.0, 30.0), p, seed=11)
    b = ca.simulate_channel(ws, (30.0, 30.0), p, seed=np.int64(11))
    c = ca.simulate_channel(ws, (30.0, 30.0), p, seed=12)
    for name in ["snr_db", "path_loss_db", "shadowing_db", "multipath_db"]:
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.shadowing_db, c.shadowing_db)
    assert not np.array_equal(a.multipath_db, c.multipath_db)
    assert np.array_equal(ca.simulate_channel(ws, (30.0, 30.0)).snr_db, ca.simulate_channel(ws, (30.0, 30.0), p).snr_db)
    arr = a.snr_db
    arr[0, 0] = 1e9  # properties return fresh arrays
    assert a.snr_db[0, 0] != 1e9


def test_from_snr_db() -> None:
    ws = ca.Workspace(x=(0.0, 2.0), y=(0.0, 1.0), resolution=0.5)
    snr = np.arange(8.0).reshape(2, 4)
    m = ca.ChannelMap.from_snr_db(ws, (5.0, 5.0), snr)
    assert np.array_equal(m.snr_db, snr)
    assert np.array_equal(m.at([[0.1, 0.9], [1.9, 0.1]]), [4.0, 3.0])
    with pytest.raises(ca.InvalidStateError, match="shadowing_db"):
        _ = m.shadowing_db
    with pytest.raises(ValueError, match="snr_db"):
        ca.ChannelMap.from_snr_db(ws, (5.0, 5.0), snr.T)
    with pytest.raises(ValueError, match="snr_db"):
        ca.ChannelMap.from_snr_db(ws, (5.0, 5.0), np.full((2, 4), np.nan))


# ---- parameters ----


def test_params_defaults_properties_repr_pickle() -> None:
    p = ca.ChannelParams(k_db=-12.89, n_pl=3.0, alpha=4.0, beta=10.0, fading="rician", rician_k=5.0)
    assert p == ca.ChannelParams()  # the paper's values are the defaults
    assert (p.k_db, p.n_pl, p.alpha, p.beta, p.fading, p.rician_k, p.nakagami_m) == (
        -12.89,
        3.0,
        4.0,
        10.0,
        "rician",
        5.0,
        None,
    )
    assert np.array_equal(p.theta, [-12.89, 3.0])
    for q in [p, ca.ChannelParams(fading="nakagami", nakagami_m=2.5, beta=3.0), ca.ChannelParams(fading="none")]:
        assert pickle.loads(pickle.dumps(q)) == q
        assert eval(repr(q), {"ChannelParams": ca.ChannelParams}) == q
    assert ca.ChannelParams(fading="nakagami").nakagami_m is not None
    assert ca.ChannelParams(alpha=2.0) != p


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"alpha": float("nan")}, "alpha"),
        ({"alpha": 0.0}, "alpha"),
        ({"beta": -1.0}, "beta"),
        ({"k_db": float("inf")}, "k_db"),
        ({"n_pl": float("nan")}, "n_pl"),
        ({"rician_k": -0.1}, "rician_k"),
        ({"fading": "nakagami", "nakagami_m": 0.4}, "nakagami_m"),
        ({"fading": "rayleigh"}, "fading"),
        ({"fading": "none", "rician_k": 1.0}, "rician_k"),
        ({"nakagami_m": 2.0}, "nakagami_m"),
    ],
)
def test_bad_params_name_the_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(ca.InvalidParameterError, match=name):
        ca.ChannelParams(**kwargs)


def test_bad_simulate_and_lookup_input() -> None:
    ws = ca.Workspace(x=(0.0, 5.0), y=(0.0, 5.0), resolution=0.5)
    with pytest.raises(ValueError, match="base_station"):
        ca.simulate_channel(ws, (float("nan"), 1.0))
    with pytest.raises(ValueError, match="base_station"):
        ca.simulate_channel(ws, (1.0, 2.0, 3.0))
    for seed in [-1, 2**64, 1.5, "0"]:
        with pytest.raises(ValueError, match="seed"):
            ca.simulate_channel(ws, (10.0, 10.0), seed=seed)
    m = ca.simulate_channel(ws, (10.0, 10.0))
    with pytest.raises(ValueError, match="points"):
        m.at(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="points"):
        m.at([[np.nan, 1.0]])
    with pytest.raises(ca.OutsideWorkspaceError, match=r"points\[1\]"):
        m.at([[1.0, 1.0], [6.0, 1.0]])
