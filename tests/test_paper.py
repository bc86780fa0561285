"""The paper's claims on our implementation, with margins, at reduced sizes (paper/ and python -m paper.figures).

Each test runs the same code as ``python -m paper.figures`` (``paper.experiments``) on fewer seeds or shorter
episodes; the full-size numbers are in paper/RESULTS.md.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.evaluate import ScenarioSpec
from paper import experiments as ex
from paper import figures


@pytest.fixture(scope="module")
def fig2():
    return ex.sensitivity(8, errors=(-10, 0, 10), progress=False)


def test_fig2_npl_sensitivity_is_the_largest(fig2):
    increase = {p: fig2.increase(p, 10).mean for p in fig2.params}
    others = max(v for p, v in increase.items() if p != "n_pl")
    assert increase["n_pl"] > 3.0 * others, increase
    # The path-loss parameters dominate the shadowing parameters (the paper's "negligible" for alpha, beta).
    assert increase["k_db"] > 3.0 * max(abs(increase["alpha"]), abs(increase["beta"])), increase


def test_fig2_alpha_cancels_and_theta_errors_only_add(fig2):
    a = fig2.anmse
    # Without a nugget or multipath alpha-hat cancels in Eq. 7: the curve is exactly flat.
    alpha = a[:, fig2.params.index("alpha")]
    np.testing.assert_allclose(alpha, np.broadcast_to(alpha[:, [1]], alpha.shape), rtol=1e-9)
    # Eq. 7 is linear in theta-hat, so the mean of +-delta is the exact value plus the quadratic term of Eq. 8.
    for p in ("k_db", "n_pl"):
        v = a[:, fig2.params.index(p)]
        assert np.all((v[:, 0] + v[:, 2]) / 2.0 > v[:, 1]), p


def test_fig5_jchnl_anmse_falls_faster_than_the_random_walk():
    steps = 100
    records = ex.episodes(
        ex.LEARNING,
        ["greedy_chnl", "random"],
        8,
        scenarios=[ScenarioSpec("paper_learning", {"max_episode_steps": steps})],
        progress=False,
    )
    groups = ex.by_policy(records)
    greedy = np.array([r.anmse for r in groups["greedy_chnl"]])
    walk = np.array([r.anmse for r in groups["random"]])
    assert greedy.shape == walk.shape == (8, steps)
    np.testing.assert_array_equal(greedy[:, 0] > 0, True)
    # Paired at t = 100: the random walk's ANMSE is higher on every seed, by > 5 % on average.
    ratio = walk[:, -1] / greedy[:, -1] - 1.0
    assert np.all(ratio > 0.02) and ratio.mean() > 0.05, ratio
    # The relative fall from t = 1 is at least twice the random walk's.
    fall_greedy = 1.0 - greedy[:, -1] / greedy[:, 0]
    fall_walk = 1.0 - walk[:, -1] / walk[:, 0]
    assert fall_greedy.mean() > 2.0 * fall_walk.mean(), (fall_greedy, fall_walk)


def test_fig8_aware_tracking_has_lower_trace_p_and_delivers_more():
    groups = ex.by_policy(
        ex.episodes(
            ex.TRACKING, ["greedy_tgt", "unaware"], 10, scenarios=[ScenarioSpec("paper_tracking")], progress=False
        )
    )
    aware, unaware = groups["greedy_tgt"], groups["unaware"]
    assert [r.seed for r in aware] == [r.seed for r in unaware]
    p_aware = np.array([r.mean_trace_p for r in aware])
    p_unaware = np.array([r.mean_trace_p for r in unaware])
    assert p_aware.mean() < 0.5 * p_unaware.mean(), (p_aware, p_unaware)
    assert np.sum(p_aware < p_unaware) >= 7
    pdr_aware = np.mean([r.delivery_ratio for r in aware])
    pdr_unaware = np.mean([r.delivery_ratio for r in unaware])
    assert pdr_aware > pdr_unaware + 0.4, (pdr_aware, pdr_unaware)


def test_snapshot_run_keeps_the_belief_and_the_path_does_not_depend_on_map_shape():
    overrides = {"max_episode_steps": 30}
    record, states = ex.snapshot_run(
        ex.LEARNING, "paper_learning", "greedy_chnl", times=(0, 10), overrides={**overrides, "map_shape": (100, 100)}
    )
    assert sorted(states) == [0, 10, 30]
    assert np.asarray(states[0]["std_db"]).shape == (100, 100)
    for t, st in states.items():
        assert len(st["trajectory"]) == t + 1
        np.testing.assert_array_equal(np.asarray(st["trajectory"]), record.positions[: t + 1])
    default, _ = ex.snapshot_run(ex.LEARNING, "paper_learning", "greedy_chnl", overrides=overrides)
    np.testing.assert_array_equal(record.positions, default.positions)
    assert record.world is not None and record.world.prior_measurements.shape == (100, 2)


def test_beta_estimators_and_connectivity_run():
    b = ex.beta_estimators(2, progress=False)
    assert b.beta_eq6.shape == b.beta_ml.shape == b.beta_ml_nugget.shape == (2,)
    assert np.all(b.beta_ml > 0) and b.nugget == pytest.approx(8.47, abs=0.01)
    assert set(b.anmse) == {"true", "eq6", "ml", "ml_nugget"}
    c = ex.connectivity(3, progress=False)
    assert np.all((c.connected > 0.3) & (c.connected < 1.0))
    assert c.disc_radius == pytest.approx(10 ** ((-12.89 + 55.0) / 30.0))


def test_cli_writes_figures_and_results(tmp_path):
    out = tmp_path / "figures"
    args = ["--only", "fig8", "--realizations", "2", "--workers", "1", "--out", str(out), "--no-progress"]
    assert figures.main(args) == 0
    for name in ("fig8",):
        assert (out / f"{name}.png").stat().st_size > 10_000
        assert (out / f"{name}.pdf").read_bytes().startswith(b"%PDF")
    text = (tmp_path / "RESULTS.md").read_text()
    assert "## Fig. 8" in text and "figures/fig8.png" in text and "Fig. 9" not in text
    saved = json.loads((out / "results.json").read_text())
    assert set(saved["sections"]) == {"fig8"} and saved["sections"]["fig8"]["n"] == 2
    # --only keeps the other sections of the last run.
    assert (
        figures.main(["--only", "fig9", "--realizations", "2", "--workers", "1", "--out", str(out), "--no-progress"])
        == 0
    )
    saved = json.loads((out / "results.json").read_text())
    assert set(saved["sections"]) == {"fig8", "fig9"}
    text = (tmp_path / "RESULTS.md").read_text()
    assert text.index("## Fig. 8") < text.index("## Fig. 9")


def test_fig5_anmse_on_the_workspace_grid_rebuilds_the_envs_on_the_belief_grid():
    # paper.anmse_grid rebuilds the predictor from the episode's measurements: equal to the env's ANMSE on the
    # belief grid (checked inside run), close to it on the 100 x 100 workspace grid.
    from paper.anmse_grid import run

    values = run("greedy_chnl", 10000, [5, 20])
    assert sorted(values) == [5, 20]
    for v in values.values():
        assert 0.95 < v["truth_anmse"] / v["belief_anmse"] < 1.05
        assert 0.8 < v["truth_realized"] / v["belief_realized"] < 1.2
