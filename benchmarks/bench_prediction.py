"""Channel prediction: one environment step of the belief update, Rust (incremental) vs numpy (re-solve).

One step = add one measurement, then refresh the belief mean and variance maps (Eq. 7 and
Eq. 10, theta and alpha estimated by GLS, beta given) on a 32 x 32 or 64 x 64 grid.

* Rust: ``ChannelPredictor.add`` (O(k^2 + kM): one new row of the Cholesky factor and of
  w = L^-1 r') followed by ``belief_maps`` (O(M)).
* numpy: the straightforward implementation that rebuilds R' (k x k) and r' (k x M) and solves
  the full system every step (``np.linalg.solve`` with all right-hand sides at once):
  O(k^3 + k^2 M).

Both compute the same maps; the table reports their largest difference as a check.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import commaware as ca
import numpy as np

try:  # numpy's multi-threaded BLAS can be slower than one thread on a small, busy machine
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - optional
    threadpool_limits = None

BS = np.array([30.0, 30.0])
BETA = 10.0
KS = (100, 200, 300, 500, 1000)
SIDES = (32, 64)
FIG = Path(__file__).resolve().parent / "figures" / "prediction.png"


def numpy_maps(X: np.ndarray, y: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 4 (GLS theta, alpha), Eq. 7 mean and Eq. 10 variance on the grid G, from scratch."""
    k = len(X)
    Rp = np.exp(-np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2) / BETA)
    rp = np.exp(-np.linalg.norm(X[:, None, :] - G[None, :, :], axis=2) / BETA)  # (k, M)
    H = np.column_stack([np.ones(k), -10.0 * np.log10(np.linalg.norm(X - BS, axis=1))])
    h = np.column_stack([np.ones(len(G)), -10.0 * np.log10(np.linalg.norm(G - BS, axis=1))])
    S = np.linalg.solve(Rp, np.column_stack([y, H, rp]))  # R'^-1 [y H r']
    Ry, RH, Rr = S[:, 0], S[:, 1:3], S[:, 3:]
    A = H.T @ RH
    theta = np.linalg.solve(A, H.T @ Ry)
    resid = y - H @ theta
    alpha = resid @ (Ry - RH @ theta) / k
    mean = h @ theta + rp.T @ (Ry - RH @ theta)
    g = h.T - H.T @ Rr  # (2, M)
    var = alpha * (1.0 - np.einsum("km,km->m", rp, Rr)) + alpha * np.einsum("im,ij,jm->m", g, np.linalg.inv(A), g)
    return mean, np.maximum(var, 0.0)


def data(k: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    X = rng.uniform(0.0, 50.0, (k, 2))
    d = np.linalg.norm(X - BS, axis=1)
    y = -12.89 - 30.0 * np.log10(d) + rng.normal(0.0, 2.0, k)
    return X, y


def measure(k: int, side: int, reps_rust: int, reps_numpy: int) -> tuple[float, float, str, float]:
    """Best-of-reps seconds per step (Rust, numpy) at k measurements (consecutive steps
    k -> k + reps), numpy's BLAS threads of its best time, and the largest relative map
    difference between the two."""
    rng = np.random.default_rng(k + side)
    n_extra = max(reps_rust, reps_numpy)
    X, y = data(k + n_extra, rng)
    ws = ca.Workspace(x=(0.0, 50.0), y=(0.0, 50.0), resolution=50.0 / side)
    G = ws.grid_points()
    pred = ca.ChannelPredictor(BS, beta=BETA)
    pred.fit(X[:k], y[:k])
    pred.set_belief_grid(ws)
    rust = []
    for i in range(k, k + reps_rust):
        t0 = time.perf_counter()
        pred.add(X[i], y[i])
        pred.belief_maps()
        rust.append(time.perf_counter() - t0)
    numpy_t, best_threads = np.inf, "default"
    for threads in ("default", 1) if threadpool_limits is not None else ("default",):
        ctx = contextlib.nullcontext() if threads == "default" else threadpool_limits(limits=threads)
        with ctx:
            for i in range(k, k + reps_numpy):
                t0 = time.perf_counter()
                nm, nv = numpy_maps(X[: i + 1], y[: i + 1], G)
                t = time.perf_counter() - t0
                if t < numpy_t:
                    numpy_t, best_threads = t, str(threads)
    # Same state (k + reps_numpy measurements) on both sides: compare the maps.
    check = ca.ChannelPredictor(BS, beta=BETA)
    check.fit(X[:k], y[:k])
    check.set_belief_grid(ws)
    for i in range(k, k + reps_numpy):
        check.add(X[i], y[i])
    cm, cv = check.belief_maps()
    diff = max(np.abs(cm.ravel() - nm).max() / np.abs(nm).max(), np.abs(cv.ravel() - nv).max() / nv.max())
    return float(np.min(rust)), float(numpy_t), best_threads, float(diff)


def slope(ks, ts) -> float:
    """Exponent p of t ~ k^p (least squares in log-log)."""
    return float(np.polyfit(np.log(ks), np.log(ts), 1)[0])


def plot(results: dict[int, list[tuple[int, float, float]]]) -> None:
    from baselines.results import write_figure
    from baselines.style import COLORS, MARKERS, figure

    fig = figure(6.0, 4.2)
    ax = fig.subplots()
    for i, side in enumerate(SIDES):
        rows = results[side]
        ks = [r[0] for r in rows]
        style = {"marker": MARKERS[i], "color": COLORS[i]}
        ax.loglog(ks, [r[1] * 1e3 for r in rows], **style, label=f"Rust incremental, {side}x{side}")
        ax.loglog(ks, [r[2] * 1e3 for r in rows], **style, ls="--", label=f"numpy re-solve, {side}x{side}")
    ks = np.array([r[0] for r in results[SIDES[0]]], float)
    t0 = results[SIDES[0]][0][1] * 1e3
    ax.loglog(ks, t0 * ks / ks[0], color="0.6", lw=0.8, ls=":", label="proportional to k")
    ax.set_xlabel("measurements k")
    ax.set_ylabel("time per step [ms]")
    ax.set_title("add one measurement + refresh belief mean & variance")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    write_figure(FIG, fig, dpi=120)


def run(quick: bool) -> str:
    reps_rust, reps_numpy = (5, 2) if quick else (40, 5)
    results: dict[int, list[tuple[int, float, float]]] = {}
    lines = [
        "## Channel prediction: per-step belief update\n",
        "One step = `add` one measurement, then refresh the belief mean (Eq. 7) and variance (Eq. 10) "
        f"maps; theta and alpha estimated (GLS, Eq. 4), beta = {BETA} m given. Rust: incremental "
        "factor, O(k^2 + kM). numpy: rebuild R' and r' and `np.linalg.solve` the full system each "
        f"step, O(k^3 + k^2 M). Best of {reps_rust} (Rust) / {reps_numpy} (numpy) consecutive steps "
        "(the machine is shared: the minimum is the least disturbed); both include the Python call. "
        "numpy runs with its default BLAS threads and, where threadpoolctl is installed, also with one; "
        "the table keeps the faster. Rust's `add` runs on one thread. "
        "'max rel. diff' compares the two maps.\n",
        "| k | grid | Rust [ms] | numpy [ms] | numpy BLAS threads | numpy / Rust | max rel. diff |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for side in SIDES:
        results[side] = []
        for k in KS:
            tr, tn, threads, diff = measure(k, side, reps_rust, reps_numpy)
            results[side].append((k, tr, tn))
            lines.append(
                f"| {k} | {side}x{side} | {tr * 1e3:.3f} | {tn * 1e3:.1f} | {threads} | {tn / tr:.0f}x | {diff:.1e} |"
            )
    lines.append("")
    for side in SIDES:
        rows = results[side]
        ks = [r[0] for r in rows]
        lines.append(
            f"Scaling in k ({side}x{side}): Rust time ~ k^{slope(ks, [r[1] for r in rows]):.2f}, "
            f"numpy ~ k^{slope(ks, [r[2] for r in rows]):.2f}."
        )
    plot(results)
    lines.append(f"\n![prediction](benchmarks/figures/{FIG.name})\n")
    return "\n".join(lines)


if __name__ == "__main__":
    print(run(quick=False))
