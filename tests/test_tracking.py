"""Target tracking over a packet-dropping link (Sec. III-B, Eq. 14-18) against numpy references."""

import decimal
import math
import pickle

import commaware as ca
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

PAPER = {"eta": 0.05, "eps": 0.01, "rho": 5.0, "r_s": 5.0}


# ---- independent numpy references ----------------------------------------------------------


def g_ref(r, eta, eps, r_s):
    return eta * (r - r_s) ** 2 + eps


def noise_cov_ref(robot, target, eta=0.05, eps=0.01, rho=5.0, r_s=5.0):
    """Lambda from its eigen-decomposition: eigenvalue g along q - x, rho g across (phi = 0 at r = 0)."""
    d = np.asarray(robot, float) - np.asarray(target, float)
    r = float(np.hypot(*d))
    u = d / r if r > 0 else np.array([1.0, 0.0])
    w = np.array([-u[1], u[0]])
    g = g_ref(r, eta, eps, r_s)
    return g * np.outer(u, u) + rho * g * np.outer(w, w)


class NumpyKalman:
    """The textbook Kalman filter over a packet-dropping link, Eq. 15 as written."""

    def __init__(self, A, Theta, x0, P0):
        self.A, self.Theta = np.asarray(A, float), np.asarray(Theta, float)
        self.x, self.P = np.asarray(x0, float), np.asarray(P0, float)
        self.J = np.linalg.inv(self.P)

    def step(self, z, Lam, received):
        x_pred = self.A @ self.x
        P_pred = self.A @ self.P @ self.A.T + self.Theta
        J_pred = np.linalg.inv(self.A @ np.linalg.inv(self.J) @ self.A.T + self.Theta)  # Eq. 16
        lam = 1.0 if received else 0.0
        K = P_pred @ np.linalg.inv(P_pred + Lam)
        self.x = x_pred + lam * K @ (z - x_pred)
        self.P = P_pred - lam * K @ P_pred
        self.J = J_pred + lam * np.linalg.inv(Lam)
        return self.x, self.P


def random_spd(rng, scale=1.0):
    m = rng.normal(size=(2, 2))
    return scale * (m @ m.T + 0.1 * np.eye(2))


def assert_rel(a, b, rtol):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(np.max(np.abs(b)), np.finfo(float).tiny)
    assert np.max(np.abs(a - b)) <= rtol * scale, f"{a} != {b}"


# ---- sensing model ---------------------------------------------------------------------------


def test_noise_cov_matches_the_eigen_construction_at_many_angles():
    target = np.array([2.0, -1.0])
    for k in range(24):
        phi = 0.05 + k * 2 * math.pi / 24
        r = 0.3 + 0.7 * k
        robot = target + r * np.array([math.cos(phi), math.sin(phi)])
        lam = ca.sensing_noise_cov(robot, target)
        assert lam.shape == (2, 2)
        assert lam.dtype == np.float64
        assert_rel(lam, noise_cov_ref(robot, target), 1e-13)
        # T^T L T with T = R(phi)^T, the world-to-line-of-sight rotation.
        T = np.array([[math.cos(phi), math.sin(phi)], [-math.sin(phi), math.cos(phi)]])
        g = g_ref(r, 0.05, 0.01, 5.0)
        assert_rel(lam, T.T @ np.diag([g, 5.0 * g]) @ T, 1e-13)
        # The eigenvector of the smaller eigenvalue g is along q - x (the line of sight).
        vals, vecs = np.linalg.eigh(lam)
        np.testing.assert_allclose(vals, [g, 5.0 * g], rtol=1e-12)
        u = (robot - target) / r
        assert abs(abs(vecs[:, 0] @ u) - 1.0) < 1e-12


def test_usual_ccw_rotation_would_be_wrong():
    """Documents the sign ambiguity of T: R(phi)^T L R(phi) puts g along the mirrored direction."""
    phi = 0.7
    robot, target = np.array([math.cos(phi), math.sin(phi)]) * 3.0, np.zeros(2)
    R = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    g = g_ref(3.0, 0.05, 0.01, 5.0)
    wrong = R.T @ np.diag([g, 5.0 * g]) @ R
    lam = ca.sensing_noise_cov(robot, target)
    assert np.max(np.abs(lam - wrong)) > 0.1 * g


def test_zero_range_takes_phi_zero():
    g = g_ref(0.0, 0.05, 0.01, 5.0)
    np.testing.assert_array_equal(ca.sensing_noise_cov((1.0, 2.0), (1.0, 2.0)), np.diag([g, 5.0 * g]))


def test_defaults_are_the_papers_and_keywords_work():
    m = ca.SensingModel()
    assert (m.eta, m.eps, m.rho, m.r_s) == (0.05, 0.01, 5.0, 5.0)
    robot, target = (3.0, -4.0), (10.0, 1.0)
    np.testing.assert_array_equal(ca.sensing_noise_cov(robot, target), ca.sensing_noise_cov(robot, target, **PAPER))
    np.testing.assert_array_equal(m.noise_cov(robot, target), ca.sensing_noise_cov(robot, target))
    other = {"eta": 0.2, "eps": 0.5, "rho": 0.5, "r_s": 0.0}
    assert_rel(ca.sensing_noise_cov(robot, target, **other), noise_cov_ref(robot, target, **other), 1e-13)
    assert_rel(ca.SensingModel(**other).noise_cov(robot, target), noise_cov_ref(robot, target, **other), 1e-13)
    assert ca.SensingModel(rho=2.0).rho == 2.0
    assert ca.SensingModel(rho=2.0).eta == 0.05
    assert ca.SensingModel().range_variance(7.0) == pytest.approx(0.05 * 4 + 0.01, rel=1e-15)


def test_info_trace_is_the_closed_form():
    for robot, target in [((0.0, 0.0), (3.0, 4.0)), ((-5.0, 2.0), (8.0, 8.0)), ((1.0, 1.0), (1.0, 1.0))]:
        r = math.dist(robot, target)
        g = g_ref(r, 0.05, 0.01, 5.0)
        expect = (1.0 + 1.0 / 5.0) / g
        assert ca.sensing_info_trace(robot, target) == pytest.approx(expect, rel=1e-14)
        assert ca.SensingModel().info_trace(robot, target) == pytest.approx(expect, rel=1e-14)
        assert np.trace(np.linalg.inv(ca.sensing_noise_cov(robot, target))) == pytest.approx(expect, rel=1e-12)
    assert ca.sensing_info_trace((0, 0), (0, 1), rho=2.0, eps=1.0) == pytest.approx(
        1.5 / g_ref(1.0, 0.05, 1.0, 5.0), rel=1e-14
    )


def test_sensing_model_pickles_and_compares():
    m = ca.SensingModel(eta=0.1, r_s=3.0)
    back = pickle.loads(pickle.dumps(m))
    assert back == m
    assert repr(back) == "SensingModel(eta=0.1, eps=0.01, rho=5.0, r_s=3.0)"


@settings(max_examples=200, deadline=None)
@given(
    robot=st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
    target=st.tuples(st.floats(-100, 100), st.floats(-100, 100)),
    eta=st.floats(1e-3, 2.0),
    eps=st.floats(1e-3, 2.0),
    rho=st.floats(0.05, 20.0),
    r_s=st.floats(0.0, 30.0),
)
def test_noise_cov_random_cases(robot, target, eta, eps, rho, r_s):
    lam = ca.sensing_noise_cov(robot, target, eta=eta, eps=eps, rho=rho, r_s=r_s)
    ref = noise_cov_ref(robot, target, eta=eta, eps=eps, rho=rho, r_s=r_s)
    assert_rel(lam, ref, 1e-12)
    assert lam[0, 1] == lam[1, 0]
    assert np.all(np.linalg.eigvalsh(lam) > 0)


# ---- Kalman filter (Eq. 15-16) ---------------------------------------------------------------


def stable(A, radius=0.99):
    """A scaled so that its spectral radius is at most `radius` (a target that does not escape)."""
    return A * min(1.0, radius / np.max(np.abs(np.linalg.eigvals(A))))


def test_filter_matches_numpy_with_random_drops():
    rng = np.random.default_rng(0)
    for _trial in range(5):
        A = stable(rng.normal(scale=0.5, size=(2, 2)) + 0.7 * np.eye(2))
        Theta, P0 = random_spd(rng, 0.2), random_spd(rng, 3.0)
        x0 = rng.normal(size=2)
        kf, ref = ca.PacketDropKalman(A, Theta, x0, P0), NumpyKalman(A, Theta, x0, P0)
        for _ in range(300):
            robot, z = rng.uniform(-20, 20, size=2), rng.uniform(-20, 20, size=2)
            lam = ca.sensing_noise_cov(robot, kf.x)
            received = bool(rng.random() < 0.5)
            x_pred, P_pred = kf.predict()
            np.testing.assert_allclose(x_pred, A @ ref.x, rtol=1e-10, atol=1e-12)
            assert_rel(P_pred, A @ ref.P @ A.T + Theta, 1e-10)
            x, P = kf.step(z, lam, received)
            x_ref, P_ref = ref.step(z, lam, received)
            np.testing.assert_allclose(x, x_ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(x_ref)))
            assert_rel(P, P_ref, 1e-10)
            assert_rel(kf.information, ref.J, 1e-10)
            # J (Eq. 16) and P (Eq. 15) are separate recursions: they agree up to cond(P) eps.
            assert_rel(kf.information @ P, np.eye(2), 1e-13 * np.linalg.cond(P))
            assert P[0, 1] == P[1, 0]
            assert kf.trace_p == pytest.approx(np.trace(P_ref), rel=1e-10)
            np.testing.assert_array_equal(kf.x, x)
            np.testing.assert_array_equal(kf.P, P)


def test_dropped_packet_ignores_the_measurement():
    A, Theta = np.array([[1.0, 0.1], [0.0, 1.0]]), 0.1 * np.eye(2)
    kf = ca.PacketDropKalman(A, Theta, [1.0, 2.0], np.eye(2))
    x, P = kf.step([1e3, -1e3], np.eye(2), False)
    np.testing.assert_array_equal(x, A @ [1.0, 2.0])
    np.testing.assert_allclose(P, A @ A.T + Theta, rtol=1e-15)


def test_properties_are_fresh_arrays():
    kf = ca.PacketDropKalman(np.eye(2), 0.1 * np.eye(2), [0.0, 0.0], np.eye(2))
    x, P, J = kf.x, kf.P, kf.information
    x[:] = 99.0
    P[:] = 99.0
    J[:] = 99.0
    assert kf.x is not kf.x
    np.testing.assert_array_equal(kf.x, [0.0, 0.0])
    np.testing.assert_array_equal(kf.P, np.eye(2))
    np.testing.assert_array_equal(kf.information, np.eye(2))
    np.testing.assert_array_equal(kf.A, np.eye(2))
    np.testing.assert_array_equal(kf.process_cov, 0.1 * np.eye(2))


def test_accepts_lists_and_numpy_bool():
    kf = ca.PacketDropKalman([[1, 0], [0, 1]], [[0.1, 0], [0, 0.1]], (0, 0), [[1, 0], [0, 1]])
    x1, _ = kf.step([1, 1], [[1, 0], [0, 1]], np.bool_(True))
    assert x1.dtype == np.float64
    assert np.all(x1 > 0)


class DecimalKalman:
    """Eq. 15-16 in 60-digit decimal arithmetic: an effectively exact reference for ill-conditioned cases."""

    def __init__(self, A, Theta, x0, P0):
        self.A, self.Theta, self.x, self.P = dec(A), dec(Theta), dec(x0), dec(P0)
        self.J = _inv(self.P)

    def step(self, z, Lam, received):
        A, At = self.A, _t(self.A)
        x_pred = _mv(A, self.x)
        P_pred = _add(_mm(_mm(A, self.P), At), self.Theta)
        J_pred = _inv(_add(_mm(_mm(A, _inv(self.J)), At), self.Theta))
        if received:
            Lam = dec(Lam)
            K = _mm(P_pred, _inv(_add(P_pred, Lam)))
            innovation = [zi - xi for zi, xi in zip(dec(z), x_pred, strict=True)]
            self.x = [xi + ki for xi, ki in zip(x_pred, _mv(K, innovation), strict=True)]
            self.P = _add(P_pred, [[-v for v in row] for row in _mm(K, P_pred)])
            self.J = _add(J_pred, _inv(Lam))
        else:
            self.x, self.P, self.J = x_pred, P_pred, J_pred

    def floats(self):
        return tuple(np.array(v, dtype=float) for v in (self.x, self.P, self.J))


def dec(a):
    """Exact conversion of a float array to nested lists of Decimal."""
    return np.vectorize(lambda v: decimal.Decimal(float(v)), otypes=[object])(np.asarray(a, float)).tolist()


def _mm(a, b):
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] for j in range(2)] for i in range(2)]


def _mv(a, v):
    return [a[0][0] * v[0] + a[0][1] * v[1], a[1][0] * v[0] + a[1][1] * v[1]]


def _t(a):
    return [[a[0][0], a[1][0]], [a[0][1], a[1][1]]]


def _add(a, b):
    return [[a[i][j] + b[i][j] for j in range(2)] for i in range(2)]


def _inv(a):
    det = a[0][0] * a[1][1] - a[0][1] * a[1][0]
    return [[a[1][1] / det, -a[0][1] / det], [-a[1][0] / det, a[0][0] / det]]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 80),
    p_drop=st.floats(0.0, 1.0),
)
# 23 drops with an unstable A (cond P = 6.5e10), then a reception: `I - K` by subtraction lost
# 13 % of P here; I - K = Lambda (P + Lambda)^-1 keeps it to cond(P) eps.
@example(seed=1077, n=25, p_drop=0.9375)
def test_filter_random_cases_match_exact_arithmetic(seed, n, p_drop):
    """Any A (also unstable): float64 can only be accurate to cond(P) eps, so tolerances scale with it."""
    rng = np.random.default_rng(seed)
    A = rng.uniform(-1.2, 1.2, size=(2, 2))
    Theta, P0 = random_spd(rng, rng.uniform(0.01, 2.0)), random_spd(rng, rng.uniform(0.01, 10.0))
    x0 = rng.normal(scale=5.0, size=2)
    kf = ca.PacketDropKalman(A, Theta, x0, P0)
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        ref = DecimalKalman(A, Theta, x0, P0)
        max_cond = 1.0
        for _ in range(n):
            lam = random_spd(rng, rng.uniform(0.01, 5.0))
            z = rng.normal(scale=10.0, size=2)
            received = bool(rng.random() >= p_drop)
            ref.step(z, lam, received)
            x_ref, P_ref, J_ref = ref.floats()
            cond = np.linalg.cond(P_ref)
            try:
                x, P = kf.step(z, lam, received)
            except ca.InvalidStateError:
                # Divergence is reported only once P is numerically singular (unstable A, drops).
                assert cond > 1e11
                return
            max_cond = max(max_cond, cond)
            assert P[0, 1] == P[1, 0]
            assert np.all(np.linalg.eigvalsh(P) > 0)
            # Measured worst case over 300 x 80 random steps: 2.4e-15 max_cond (P, J), 1e-12 (x).
            assert_rel(P, P_ref, 1e-13 * max_cond)
            assert_rel(kf.information, J_ref, 1e-13 * max_cond)
            x_scale = np.max(np.abs(x_ref)) + math.sqrt(np.max(np.abs(P_ref)))
            assert np.max(np.abs(x - x_ref)) <= 1e-10 * max_cond * x_scale


# ---- Eq. 17-18 -------------------------------------------------------------------------------


def test_expected_innovation_and_information_closed_form():
    A = np.array([[0.9, 0.2], [-0.1, 1.0]])
    Theta, P0 = np.array([[0.3, 0.05], [0.05, 0.2]]), np.array([[2.0, 0.4], [0.4, 1.0]])
    kf = ca.PacketDropKalman(A, Theta, [1.0, 1.0], P0)
    robot, target = (4.0, -2.0), (1.0, 1.0)
    lam = ca.sensing_noise_cov(robot, target)
    r = math.dist(robot, target)
    g = g_ref(r, 0.05, 0.01, 5.0)
    u = (np.array(robot) - np.array(target)) / r
    w = np.array([-u[1], u[0]])
    lam_inv = np.outer(u, u) / g + np.outer(w, w) / (5.0 * g)
    for p in [0.0, 0.25, 0.8, 1.0]:
        e_i = kf.expected_innovation(lam, p)
        assert_rel(e_i, p * lam_inv, 1e-12)
        assert np.trace(e_i) == pytest.approx(p * ca.sensing_info_trace(robot, target), rel=1e-12, abs=0)
        e_j = kf.expected_information(lam, p)
        assert_rel(e_j, np.linalg.inv(A @ P0 @ A.T + Theta) + p * lam_inv, 1e-12)
    # Eq. 17 is the average of the two outcomes of Eq. 16: p J(received) + (1 - p) J(dropped).
    k1, k0 = pickle.loads(pickle.dumps(kf)), pickle.loads(pickle.dumps(kf))
    k1.step([0.0, 0.0], lam, True)
    k0.step([0.0, 0.0], lam, False)
    assert_rel(kf.expected_information(lam, 0.3), 0.3 * k1.information + 0.7 * k0.information, 1e-12)


# ---- calibration -----------------------------------------------------------------------------


def test_filter_is_calibrated_monte_carlo():
    """NEES e^T P^-1 e of a consistent filter is chi^2(2): mean 2, variance 4, at every step."""
    rng = np.random.default_rng(1)
    A = np.array([[0.98, 0.1], [-0.1, 0.98]])
    Theta = np.array([[0.3, 0.1], [0.1, 0.2]])
    L_theta = np.linalg.cholesky(Theta)
    P0 = 2.0 * np.eye(2)
    runs, steps = 3000, 20
    nees = np.empty(runs)
    for i in range(runs):
        kf = ca.PacketDropKalman(A, Theta, np.zeros(2), P0)
        x = rng.normal(scale=math.sqrt(2.0), size=2)
        robot = rng.uniform(-10, 10, size=2)
        for _ in range(steps):
            x = A @ x + L_theta @ rng.normal(size=2)
            lam = noise_cov_ref(robot, x)
            z = x + np.linalg.cholesky(lam) @ rng.normal(size=2)
            kf.step(z, lam, bool(rng.random() < 0.5))
        e = x - kf.x
        nees[i] = e @ kf.information @ e
    se = 2.0 / math.sqrt(runs)  # sd of chi^2(2) is 2
    assert abs(nees.mean() - 2.0) < 4.0 * se, f"mean NEES {nees.mean():.4f}, expected 2 +- {se:.4f}"


# ---- pickle ----------------------------------------------------------------------------------


def test_pickle_round_trip_continues_bit_identically():
    rng = np.random.default_rng(3)
    kf = ca.PacketDropKalman(np.array([[1.0, 0.1], [0.0, 0.9]]), 0.2 * np.eye(2), [1.0, -1.0], 3.0 * np.eye(2))
    for _ in range(7):
        kf.step(rng.normal(size=2), random_spd(rng), bool(rng.random() < 0.5))
    back = pickle.loads(pickle.dumps(kf))
    for attr in ["x", "P", "information", "A", "process_cov"]:
        np.testing.assert_array_equal(getattr(back, attr), getattr(kf, attr))
    for _ in range(5):
        z, lam, rec = rng.normal(size=2), random_spd(rng), bool(rng.random() < 0.5)
        a, b = kf.step(z, lam, rec), back.step(z, lam, rec)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        np.testing.assert_array_equal(kf.information, back.information)


@pytest.mark.parametrize("state", [-np.eye(2), np.eye(3), np.array([[1.0, np.nan], [np.nan, 1.0]])])
def test_setstate_rejects_a_bad_information_matrix(state):
    kf = ca.PacketDropKalman(np.eye(2), np.eye(2), [0.0, 0.0], np.eye(2))
    with pytest.raises(ValueError, match="information"):
        kf.__setstate__(state)
    np.testing.assert_array_equal(kf.information, np.eye(2))


# ---- bad input -------------------------------------------------------------------------------

GOOD = {"A": np.eye(2), "process_cov": 0.1 * np.eye(2), "x0": np.zeros(2), "P0": np.eye(2)}


@pytest.mark.parametrize(
    ("arg", "value"),
    [
        ("A", np.eye(3)),
        ("A", np.array([[np.nan, 0.0], [0.0, 1.0]])),
        ("process_cov", np.array([[1.0, 2.0], [2.0, 1.0]])),
        ("process_cov", np.zeros((2, 2))),
        ("process_cov", np.array([[1.0, 0.5], [0.0, 1.0]])),
        ("x0", np.zeros(3)),
        ("x0", np.array([np.inf, 0.0])),
        ("P0", -np.eye(2)),
        ("P0", np.array([[1.0, 1.0], [1.0, 1.0]])),
        ("P0", np.eye(2)[:1]),
    ],
)
def test_constructor_rejects_bad_input(arg, value):
    kwargs = dict(GOOD, **{arg: value})
    with pytest.raises(ca.CommawareError, match=arg):
        ca.PacketDropKalman(kwargs["A"], kwargs["process_cov"], kwargs["x0"], kwargs["P0"])


def test_non_pd_covariances_raise_not_positive_definite():
    with pytest.raises(ca.NotPositiveDefiniteError, match="P0"):
        ca.PacketDropKalman(np.eye(2), np.eye(2), [0, 0], [[1.0, 2.0], [2.0, 1.0]])
    kf = ca.PacketDropKalman(np.eye(2), np.eye(2), [0, 0], np.eye(2))
    with pytest.raises(ca.NotPositiveDefiniteError, match="meas_cov"):
        kf.step([0, 0], [[0.0, 0.0], [0.0, 1.0]], True)


@pytest.mark.parametrize(
    ("z", "meas_cov", "name"),
    [
        ([np.nan, 0.0], np.eye(2), "z"),
        ([0.0, 0.0, 0.0], np.eye(2), "z"),
        ([0.0, 0.0], np.eye(3), "meas_cov"),
        ([0.0, 0.0], np.array([[1.0, 0.0], [0.0, np.nan]]), "meas_cov"),
        ([0.0, 0.0], -np.eye(2), "meas_cov"),
    ],
)
@pytest.mark.parametrize("received", [True, False])
def test_step_rejects_bad_input_and_keeps_state(z, meas_cov, name, received):
    kf = ca.PacketDropKalman(np.eye(2), np.eye(2), [1.0, 2.0], np.eye(2))
    with pytest.raises(ValueError, match=name):
        kf.step(z, meas_cov, received)
    np.testing.assert_array_equal(kf.x, [1.0, 2.0])
    np.testing.assert_array_equal(kf.P, np.eye(2))


@pytest.mark.parametrize("p", [-0.1, 1.0001, float("nan"), float("inf")])
def test_p_connect_outside_unit_interval(p):
    kf = ca.PacketDropKalman(np.eye(2), np.eye(2), [0, 0], np.eye(2))
    with pytest.raises(ca.InvalidParameterError, match="p_connect"):
        kf.expected_innovation(np.eye(2), p)
    with pytest.raises(ca.InvalidParameterError, match="p_connect"):
        kf.expected_information(np.eye(2), p)


def test_divergence_raises_instead_of_nan():
    kf = ca.PacketDropKalman(10.0 * np.eye(2), np.eye(2), [1.0, 1.0], np.eye(2))
    with pytest.raises(ca.InvalidStateError, match="diverged"):
        for _ in range(1000):
            kf.step([0.0, 0.0], np.eye(2), False)
    assert np.all(np.isfinite(kf.P))
    # The last accepted state is still a valid filter (it pickles).
    back = pickle.loads(pickle.dumps(kf))
    np.testing.assert_array_equal(back.P, kf.P)


def test_divergence_of_an_anisotropic_system_keeps_a_picklable_state():
    kf = ca.PacketDropKalman(np.diag([1.5, 0.2]), 1e-3 * np.eye(2), [1.0, 1.0], np.eye(2))
    with pytest.raises(ca.InvalidStateError):
        for _ in range(1000):
            kf.step([0.0, 0.0], np.eye(2), False)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(kf)).information, kf.information)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"eta": 0.0}, "eta"),
        ({"eta": -1.0}, "eta"),
        ({"eps": 0.0}, "eps"),
        ({"rho": float("nan")}, "rho"),
        ({"r_s": -1.0}, "r_s"),
        ({"r_s": float("inf")}, "r_s"),
    ],
)
def test_sensing_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ca.InvalidParameterError, match=name):
        ca.sensing_noise_cov((0, 0), (1, 1), **kwargs)
    with pytest.raises(ca.InvalidParameterError, match=name):
        ca.sensing_info_trace((0, 0), (1, 1), **kwargs)
    with pytest.raises(ca.InvalidParameterError, match=name):
        ca.SensingModel(**kwargs)


@pytest.mark.parametrize(
    ("robot", "target", "name"),
    [
        ((np.nan, 0.0), (1.0, 1.0), "robot"),
        ((0.0, 0.0, 0.0), (1.0, 1.0), "robot"),
        ((0.0, 0.0), (np.inf, 1.0), "target"),
        ((0.0, 0.0), (1.0,), "target"),
        ((0.0, 0.0), (1e200, 0.0), "target"),
    ],
)
def test_sensing_rejects_bad_positions(robot, target, name):
    with pytest.raises(ValueError, match=name):
        ca.sensing_noise_cov(robot, target)
    with pytest.raises(ValueError, match=name):
        ca.SensingModel().noise_cov(robot, target)
