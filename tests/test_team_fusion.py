"""The team station's Kalman fusion (information form, several received observations per step) against numpy.

An independent reference of the station's target covariance: from P(0|0) = P0, each step
P(t+1|t) = A P A^T + Theta (Eq. 15) and P(t+1|t+1)^-1 = P(t+1|t)^-1 + sum over the robots whose packet was
received of Lambda(q_i(t+1), x(t+1))^-1, with Lambda of Sec. III-B built from its eigen-decomposition (range
noise g(r) along q - x, bearing noise rho g(r) across). The covariance does not depend on the observations' values,
so only the public positions, the true target and the received flags are needed.
"""

import commaware as ca
import numpy as np
import pytest

from tests.test_tracking import noise_cov_ref


def station_trace_p_reference(team: ca.Team, seed: int, actions: np.ndarray) -> tuple[list[float], list[float]]:
    """(numpy tr P, the team's tr P) after each step of ``actions`` (steps x robots x 2) from ``reset(seed)``."""
    d = team.to_dict()
    A = np.asarray(d["target_a"], float).reshape(2, 2)
    Theta = np.asarray(d["process_cov"], float).reshape(2, 2)
    P = np.asarray(d["target_p0"], float).reshape(2, 2)
    sensing = {k: d[k] for k in ("eta", "eps", "rho", "r_s")}
    _, _, team_info = team.reset(seed)
    ours, theirs = [], []
    assert team_info["trace_p"] == pytest.approx(np.trace(P), rel=1e-12)
    for a in actions:
        _, _, _, infos, team_info = team.step(a)
        x = team.target()
        J = np.linalg.inv(A @ P @ A.T + Theta)
        for q, info in zip(team.positions(), infos, strict=True):
            if info["received"]:
                J = J + np.linalg.inv(noise_cov_ref(q, x, **sensing))
        P = np.linalg.inv(J)
        ours.append(float(np.trace(P)))
        theirs.append(float(team_info["trace_p"]))
    return ours, theirs


THREE = [(27.0, 20.0), (10.0, 40.0), (45.0, 5.0)]


@pytest.mark.parametrize(
    ("preset", "overrides", "seed", "must_see"),
    [
        ("team_tracking", {}, 10_000, {2}),
        ("team_tracking", {"n_robots": 3, "robot_starts": THREE}, 10_001, {3}),
        # A stricter link: steps with no packet, one and two of three received.
        ("team_tracking", {"n_robots": 3, "robot_starts": THREE, "threshold_db": -50.0}, 10_005, {0, 1, 2}),
        ("team_split", {}, 10_002, {2}),
        (
            "team_tracking",
            {"n_robots": 8, "robot_starts": [(5.0 * i + 2.0, 47.0 - 5.0 * i) for i in range(8)]},
            10_003,
            {8},
        ),
    ],
)
def test_station_covariance_is_the_information_sum_of_received_observations(preset, overrides, seed, must_see):
    team = ca.Team(preset, **overrides)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(120, team.n_robots, 2)).astype(np.float32)
    ours, theirs = station_trace_p_reference(team, seed, actions)
    np.testing.assert_allclose(theirs, ours, rtol=1e-9)
    team.reset(seed)
    n_received = {sum(info["received"] for info in team.step(a)[3]) for a in actions}
    assert must_see <= n_received, f"the episode did not cover the fusion of {must_see - n_received} packets"


def test_a_dropped_packet_adds_no_information():
    """Standing still far from the station (every packet dropped): the covariance grows as the prediction alone."""
    team = ca.Team("team_tracking", threshold_db=200.0)  # no SNR reaches 200 dB: every packet is dropped
    d = team.to_dict()
    A = np.asarray(d["target_a"], float).reshape(2, 2)
    Theta = np.asarray(d["process_cov"], float).reshape(2, 2)
    P = np.asarray(d["target_p0"], float).reshape(2, 2)
    team.reset(10_004)
    for _ in range(20):
        _, _, _, infos, team_info = team.step(np.zeros((team.n_robots, 2), np.float32))
        assert not any(info["received"] for info in infos)
        P = A @ P @ A.T + Theta
        assert team_info["trace_p"] == pytest.approx(np.trace(P), rel=1e-12)
