"""Greedy planner decisions (Sec. III): Rust against a numpy brute force, and the optimal
channel-learning step against Eq. 12's max-variance heuristic.

1. Decision time vs k for ``chnl`` (Eq. 12-13), ``tgt`` (Eq. 19-20), ``tot`` (Eq. 21) and
   ``chnl_optimal``: ``ca.plan_step`` (incremental predictor, candidates evaluated in Rust)
   against numpy evaluating the same candidate set from scratch each decision (Cholesky of R',
   triangular solves, the rank-one variance update over the belief grid for chnl_optimal).
   Both without refinement, so they evaluate the same 65 candidates; the refined Rust time is
   listed too.
2. N greedy channel-learning steps with ``chnl`` and ``chnl_optimal`` from the same prior:
   sigma^2_ave over W_f after each step and the decision time (table + PNG).

theta, alpha and beta are given (Eq. 11), so the variance depends on the positions only and the
numpy reference needs no estimator.
"""

from __future__ import annotations

import os
import time
from functools import partial
from pathlib import Path

import commaware as ca
import numpy as np
from scipy.linalg import cho_factor, solve_triangular
from scipy.stats import norm

BS = np.array([30.0, 30.0])
THETA = (-12.89, 3.0)
ALPHA, BETA = 4.0, 10.0
T_DB = -55.0
U_MAX = 2.0
N_H, N_R = 16, 4
GAMMA = 0.5
SENSING = ca.SensingModel()
TR_MAX = (1.0 + 1.0 / SENSING.rho) / SENSING.eps
FIG = Path(__file__).resolve().parent / "figures" / "planning.png"


def path_loss(X: np.ndarray) -> np.ndarray:
    return THETA[0] - 10.0 * THETA[1] * np.log10(np.linalg.norm(X - BS, axis=1))


def candidates() -> np.ndarray:
    r = U_MAX * np.arange(1, N_R + 1) / N_R
    phi = 2.0 * np.pi * np.arange(N_H) / N_H
    ring = np.stack([np.outer(r, np.cos(phi)).ravel(), np.outer(r, np.sin(phi)).ravel()], axis=1)
    return np.vstack([np.zeros((1, 2)), ring])


def corr(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    d = np.sqrt(((A[:, None, :] - B[None, :, :]) ** 2).sum(-1))
    return np.exp(-d / BETA)


def numpy_decision(ws, X, y, robot, target, objective, grid_free) -> np.ndarray:
    """The straightforward numpy planner: re-solve the kriging system, evaluate every candidate."""
    Q = robot + candidates()
    ok = ws.is_free(Q)
    L = cho_factor(corr(X, X), lower=True)[0]
    W = solve_triangular(L, corr(X, Q[ok]), lower=True, check_finite=False)
    var = ALPHA * np.maximum(1.0 - (W * W).sum(0), 0.0)
    if objective == "chnl_optimal":
        Wg = solve_triangular(L, corr(X, grid_free), lower=True, check_finite=False)
        C = corr(grid_free, Q[ok]) - Wg.T @ W  # posterior correlation (units of alpha)
        after = (ALPHA * np.maximum(1.0 - (Wg * Wg).sum(0), 0.0)).mean() - ALPHA * (C * C).mean(0) / np.maximum(
            1.0 - (W * W).sum(0), 1e-300
        )
        value = -after
    else:
        resid = solve_triangular(L, y - path_loss(X), lower=True, check_finite=False)
        mean = path_loss(Q[ok]) + W.T @ resid
        d = np.linalg.norm(Q[ok] - target, axis=1)
        tr = (1.0 + 1.0 / SENSING.rho) / (SENSING.eta * (d - SENSING.r_s) ** 2 + SENSING.eps)
        j_tgt = norm.sf((T_DB - mean) / np.sqrt(var)) * tr / TR_MAX
        value = {"chnl": var / ALPHA, "tgt": j_tgt, "tot": j_tgt + GAMMA * var / ALPHA}[objective]
    return Q[ok][int(np.argmax(value))] - robot


def predictor(X: np.ndarray, grid: np.ndarray) -> ca.ChannelPredictor:
    pred = ca.ChannelPredictor(tuple(BS), theta=THETA, alpha=ALPHA, beta=BETA)
    pred.fit(X, path_loss(X))
    pred.set_belief_grid(grid)
    return pred


def random_free(rng, ws, n) -> np.ndarray:
    X = rng.uniform(0.0, 50.0, size=(4 * n + 16, 2))
    X = X[ws.is_free(X) & (np.linalg.norm(X - BS, axis=1) > 1.0)]
    return X[:n]


def best_of(f, reps: int) -> float:
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t0)
    return min(ts)


def timing_table(quick: bool) -> str:
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 0.5, obstacles=[(10.0, 10.0, 20.0, 14.0)])
    belief = ca.Workspace((0.0, 50.0), (0.0, 50.0), 50.0 / 32, obstacles=ws.obstacles)
    grid = belief.grid_points()
    grid_free = grid[belief.free_mask().ravel()]
    rng = np.random.default_rng(0)
    robot, target = np.array([22.0, 24.0]), np.array([25.0, 27.0])
    reps = 2 if quick else 5
    rows = [
        "| objective | k | Rust, 65 cand. [ms] | Rust refined [ms] | numpy, 65 cand. [ms] | numpy / Rust | same u |",
        "|---|---|---|---|---|---|---|",
    ]
    for k in (100, 300) if quick else (100, 300, 1000):
        X = random_free(rng, ws, k)
        y = path_loss(X) + rng.normal(0.0, np.sqrt(ALPHA), k)
        pred = ca.ChannelPredictor(tuple(BS), theta=THETA, alpha=ALPHA, beta=BETA)
        pred.fit(X, y)
        pred.set_belief_grid(grid)
        for objective in ("chnl", "tgt", "tot", "chnl_optimal"):
            kw = dict(target=target, gamma=GAMMA, threshold_db=T_DB, n_headings=N_H, n_radii=N_R)
            rust = best_of(partial(ca.plan_step, ws, pred, robot, objective, U_MAX, refine=False, **kw), reps)
            refined = best_of(partial(ca.plan_step, ws, pred, robot, objective, U_MAX, **kw), reps)
            npy = best_of(partial(numpy_decision, ws, X, y, robot, target, objective, grid_free), reps)
            u_rust, _ = ca.plan_step(ws, pred, robot, objective, U_MAX, refine=False, **kw)
            same = np.allclose(u_rust, numpy_decision(ws, X, y, robot, target, objective, grid_free), atol=1e-9)
            rows.append(
                f"| {objective} | {k} | {1e3 * rust:.3f} | {1e3 * refined:.3f} | {1e3 * npy:.3f} | "
                f"{npy / rust:.1f} | {'yes' if same else 'no'} |"
            )
    return "\n".join(rows)


def study(quick: bool) -> tuple[str, dict]:
    ws = ca.Workspace((0.0, 50.0), (0.0, 50.0), 0.5, obstacles=[(10.0, 10.0, 20.0, 14.0), (32.0, 5.0, 36.0, 25.0)])
    belief = ca.Workspace((0.0, 50.0), (0.0, 50.0), 50.0 / 32, obstacles=ws.obstacles)
    grid = belief.grid_points()
    free = belief.free_mask().ravel()
    n_steps, seeds = (15, 2) if quick else (60, 5)
    curves = {"chnl": np.zeros((seeds, n_steps + 1)), "chnl_optimal": np.zeros((seeds, n_steps + 1))}
    times = {"chnl": [], "chnl_optimal": []}
    for s in range(seeds):
        rng = np.random.default_rng(100 + s)
        X0 = random_free(rng, ws, 25)
        start = random_free(rng, ws, 1)[0]
        for objective in curves:
            pred = predictor(X0, grid)
            robot = start.copy()
            curves[objective][s, 0] = pred.predict(grid[free])[1].mean()
            for t in range(n_steps):
                t0 = time.perf_counter()
                u, _ = ca.plan_step(ws, pred, robot, objective, U_MAX)
                times[objective].append(time.perf_counter() - t0)
                robot = robot + u
                pred.add(robot, float(path_loss(robot[None])[0]))
                curves[objective][s, t + 1] = pred.predict(grid[free])[1].mean()
    mean = {k: v.mean(0) for k, v in curves.items()}
    rows = [
        f"Averaged prediction variance sigma^2_ave over W_f [dB^2] after t greedy steps (mean of {seeds} seeds, "
        f"25 prior measurements, u_max = {U_MAX} m, 65 candidates + refinement, belief grid 32 x 32):\n",
        "| t | chnl (Eq. 12) | chnl_optimal | reduction |",
        "|---|---|---|---|",
    ]
    for t in sorted({0, n_steps // 4, n_steps // 2, n_steps}):
        a, b = mean["chnl"][t], mean["chnl_optimal"][t]
        rows.append(f"| {t} | {a:.4f} | {b:.4f} | {100 * (a - b) / a:.1f} % |")
    th, to = np.median(times["chnl"]), np.median(times["chnl_optimal"])
    rows.append(
        f"\nMedian decision time: chnl {1e3 * th:.3f} ms, chnl_optimal {1e3 * to:.3f} ms ({to / th:.1f}x slower)."
    )
    return "\n".join(rows), {"curves": mean, "times": times}


def plot(data: dict) -> None:
    from baselines.results import write_figure
    from baselines.style import curve_style, figure

    fig = figure(10, 4)
    a, b = fig.subplots(1, 2)
    for i, (name, c) in enumerate(data["curves"].items()):
        a.plot(np.arange(len(c)), c, **curve_style(i), label=name)
    a.set_xlabel("step t")
    a.set_ylabel("sigma^2_ave over W_f [dB^2]")
    a.set_title("Channel learning: optimal vs Eq. 12")
    a.legend()
    names = list(data["times"])
    b.bar(names, [1e3 * np.median(data["times"][n]) for n in names])
    b.set_ylabel("median decision time [ms]")
    b.set_title("Decision time (k grows from 25)")
    write_figure(FIG, fig, dpi=100)


def run(quick: bool) -> str:
    table = timing_table(quick)
    text, data = study(quick)
    plot(data)
    return "\n".join(
        [
            "## Planning (Sec. III)\n",
            "One greedy decision: Rust `ca.plan_step` (incremental predictor, O(k^2) per candidate; "
            "O(kM) for chnl_optimal) vs numpy re-solving the kriging system per decision and evaluating "
            "the same 65 candidates (16 headings x 4 radii + stay; belief grid 32 x 32 for chnl_optimal). "
            f"Best of several runs. Rust evaluates candidates on {os.environ.get('RAYON_NUM_THREADS', os.cpu_count())} "
            f"rayon threads; numpy BLAS threads: {os.environ.get('OPENBLAS_NUM_THREADS', 'default')}.\n",
            table,
            "\n### Optimal channel-learning step vs the max-variance heuristic\n",
            text,
            f"\n![planning](benchmarks/figures/{FIG.name})\n",
        ]
    )


if __name__ == "__main__":
    print(run(quick=True))
