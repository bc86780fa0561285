"""``python -m paper.anmse_grid [--seeds N] [--times 50 200]``: Fig. 5's ANMSE on the belief grid and on the workspace.

The env's ``anmse`` (Fig. 5) is Eq. 10's sum over the 32 x 32 belief grid of the predictor's variance over the
truth's energy on the same grid; the paper integrates over the workspace. The Sim exposes the predictor only on the
belief grid, so this rebuilds it after the episode from what ``render_state()`` shows (the measured cells, whose
values are the truth's there, the estimated theta and the known alpha, beta and nugget), checks that it gives the
env's ``anmse`` on the belief grid (to 1e-9 relative), and evaluates the same sums on the workspace's truth grid
(100 x 100 cells of 0.5 m on ``paper_learning``). Prints a markdown table: per policy of Fig. 5 and time, the mean
over the seeds of both and of their ratio, and the paired difference against J_chnl on each grid.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping, Sequence
from typing import Any

import commaware
import numpy as np

from baselines.policies import make_policy
from baselines.runner import make_env
from baselines.seeds import DEV
from paper.experiments import LEARNING_POLICIES

__all__ = ["grid_anmse", "main"]

ENV_ID = "commaware/ChannelLearning-v0"
PRESET = "paper_learning"


def _cell_centres(x: Sequence[float], y: Sequence[float], shape: tuple[int, int]) -> np.ndarray:
    """(ny * nx, 2) centres of an ny x nx grid over [x0, x1] x [y0, y1], row-major (y rows), as the env's maps."""
    ny, nx = shape
    cx = x[0] + (np.arange(nx) + 0.5) * (x[1] - x[0]) / nx
    cy = y[0] + (np.arange(ny) + 0.5) * (y[1] - y[0]) / ny
    gx, gy = np.meshgrid(cx, cy)
    return np.column_stack([gx.ravel(), gy.ravel()])


def _truth_at(state: Mapping[str, Any], points: np.ndarray) -> np.ndarray:
    truth = np.asarray(state["truth_snr_db"], dtype=np.float64)
    ny, nx = truth.shape
    (x0, x1), (y0, y1) = state["x"], state["y"]
    j = np.minimum(((points[:, 0] - x0) / (x1 - x0) * nx).astype(int), nx - 1)
    i = np.minimum(((points[:, 1] - y0) / (y1 - y0) * ny).astype(int), ny - 1)
    return truth[i, j]


def grid_anmse(state: Mapping[str, Any], belief_shape: tuple[int, int]) -> dict[str, float]:
    """ANMSE (Eq. 10's variance and the realised squared error, over the truth's energy) of the predictor rebuilt
    from ``state`` (``render_state()``) on the belief grid and on the truth grid (free cells of both)."""
    measured = np.asarray(state["measurements"], dtype=np.float64).reshape(-1, 2)
    predictor = commaware.ChannelPredictor(
        state["base_station"],
        theta=None,  # estimated from the measurements (GLS), as the env's (estimate_theta)
        alpha=state["predictor_alpha"],
        beta=state["predictor_beta"],
        noise_var=state["predictor_noise_var"],
    )
    predictor.fit(measured, _truth_at(state, measured))
    np.testing.assert_allclose(predictor.theta_, state["predictor_theta"], rtol=1e-9)
    truth_shape = np.asarray(state["truth_snr_db"]).shape
    resolution = (state["x"][1] - state["x"][0]) / truth_shape[1]
    workspace = commaware.Workspace(tuple(state["x"]), tuple(state["y"]), resolution, list(state["obstacles"]))
    out = {}
    for name, shape in (("belief", belief_shape), ("truth", truth_shape)):
        points = _cell_centres(state["x"], state["y"], shape)
        points = points[workspace.is_free(points)]
        mean, var = predictor.predict(points)
        truth = _truth_at(state, points)
        energy = float(np.sum(truth**2))
        out[f"{name}_anmse"] = float(np.sum(var)) / energy
        out[f"{name}_realized"] = float(np.sum((mean - truth) ** 2)) / energy
    return out


def run(policy: str, seed: int, times: Sequence[int]) -> dict[int, dict[str, float]]:
    """The grid ANMSEs of ``policy`` on ``seed`` after each of ``times`` steps (checked against the env's)."""
    env = make_env(ENV_ID, PRESET)
    shape = tuple(commaware.Scenario(PRESET).to_dict()["map_shape"])
    agent = make_policy(policy, env)
    obs, _ = env.reset(seed=seed)
    agent.reset(seed)
    out = {}
    for t in range(1, max(times) + 1):
        action, _ = agent.predict(obs)
        obs, _, _, _, info = env.step(action)
        if t in times:
            values = grid_anmse(env.unwrapped.render_state(), shape)
            np.testing.assert_allclose(values["belief_anmse"], info["anmse"], rtol=1e-9)
            np.testing.assert_allclose(values["belief_realized"], info["anmse_realized"], rtol=1e-9)
            out[t] = values
    env.close()
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m paper.anmse_grid", description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=5, help="the first N dev seeds, from 10000 (default 5)")
    parser.add_argument("--times", type=int, nargs="+", default=[50, 200], help="steps (default 50 200)")
    args = parser.parse_args(argv)
    seeds = list(DEV.seeds(args.seeds))  # the first dev seeds, as the paper's figures
    data = {p: [run(p, s, args.times) for s in seeds] for p in LEARNING_POLICIES}
    print(
        f"`python -m paper.anmse_grid --seeds {args.seeds} --times {' '.join(map(str, args.times))}` "
        f"(seeds {seeds[0]}-{seeds[-1]}, {PRESET}):\n"
    )
    print(
        "| policy | t | ANMSE, belief grid | ANMSE, workspace | ratio | realised, belief grid | realised, workspace "
        "| ratio | vs J_chnl, belief grid | vs J_chnl, workspace |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for policy, runs in data.items():
        for t in args.times:
            v = {k: np.array([r[t][k] for r in runs]) for k in runs[0][t]}
            ref = {k: np.array([r[t][k] for r in data["greedy_chnl"]]) for k in v}
            diff = [
                "(reference)" if policy == "greedy_chnl" else f"{np.mean(v[k] / ref[k] - 1):+.1%}"
                for k in ("belief_anmse", "truth_anmse")
            ]
            print(
                f"| {LEARNING_POLICIES[policy]} | {t} | {v['belief_anmse'].mean():.4e} | {v['truth_anmse'].mean():.4e} "
                f"| {np.mean(v['truth_anmse'] / v['belief_anmse']):.4f} | {v['belief_realized'].mean():.4e} "
                f"| {v['truth_realized'].mean():.4e} | {np.mean(v['truth_realized'] / v['belief_realized']):.4f} "
                f"| {diff[0]} | {diff[1]} |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
