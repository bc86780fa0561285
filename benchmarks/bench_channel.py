"""Ground-truth channel sampling (Eq. 1-2): Rust ``simulate_channel`` vs the straightforward numpy way.

numpy: build the N x N shadowing covariance alpha e^{-d/beta} over the cell centres, factor it
with a dense Cholesky (O(N^3)), multiply by a standard-normal vector, add the path loss and
Rician multipath. Rust: exact FFT circulant embedding (O(N log N)). Both include their set-up
in every call; the "factor cached" column is numpy's per-map cost if the Cholesky factor were
reused (the matmul and the draws only).
"""

from __future__ import annotations

import os
import statistics
import time

import commaware as ca
import numpy as np

EXTENT_M = 50.0
BASE_STATION = (30.0, 30.0)


def numpy_factor(pts: np.ndarray, p: ca.ChannelParams) -> np.ndarray:
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    return np.linalg.cholesky(p.alpha * np.exp(-d / p.beta))


def numpy_draw(pts: np.ndarray, chol: np.ndarray, p: ca.ChannelParams, rng: np.random.Generator) -> np.ndarray:
    n = len(pts)
    d = np.hypot(pts[:, 0] - BASE_STATION[0], pts[:, 1] - BASE_STATION[1])
    path_loss = p.k_db - 10.0 * p.n_pl * np.log10(d)
    xi = chol @ rng.standard_normal(n)
    k = p.rician_k
    h = np.sqrt(k / (k + 1.0)) + np.sqrt(0.5 / (k + 1.0)) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    omega = 10.0 * np.log10(np.abs(h) ** 2) - p.multipath_db_mean
    return path_loss + xi + omega


def timed(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` in ms."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def run(quick: bool) -> str:
    p = ca.ChannelParams()
    numpy_sizes = [20, 40] if quick else [20, 40, 60]
    rust_only = [100, 200]
    repeats = 3 if quick else 7
    rows = []
    for n in numpy_sizes + rust_only:
        ws = ca.Workspace(x=(0.0, EXTENT_M), y=(0.0, EXTENT_M), resolution=EXTENT_M / n)
        seeds = iter(range(10**6))
        rust = timed(lambda ws=ws, seeds=seeds: ca.simulate_channel(ws, BASE_STATION, p, seed=next(seeds)), repeats)
        if n in numpy_sizes:
            pts = ws.grid_points()
            rng = np.random.default_rng(0)
            full = timed(lambda pts=pts, rng=rng: numpy_draw(pts, numpy_factor(pts, p), p, rng), repeats)
            chol = numpy_factor(pts, p)
            cached = timed(lambda pts=pts, chol=chol, rng=rng: numpy_draw(pts, chol, p, rng), repeats)
            ratios = f"{full / rust:.0f}x | {cached / rust:.1f}x"
            rows.append(f"| {n} x {n} | {n * n} | {rust:.2f} | {full:.1f} | {cached:.2f} | {ratios} |")
        else:
            rows.append(f"| {n} x {n} | {n * n} | {rust:.2f} | - | - | - | - |")
    return "\n".join(
        [
            "## Channel simulator (Eq. 1-2)\n",
            f"`simulate_channel` on the {EXTENT_M:g} m x {EXTENT_M:g} m workspace, q_b = {BASE_STATION}, default "
            f"parameters (alpha {p.alpha:g} dB^2, beta {p.beta:g} m, Rician K {p.rician_k:g}), against the "
            "straightforward numpy implementation (N x N covariance, dense Cholesky, one matmul; numpy path loss and "
            "Rician draws). Both include their set-up in every call; 'factor cached' is numpy without the "
            f"Cholesky (matmul and draws only). Median of {repeats} runs. numpy is not run at 100 x 100 and above "
            "(the covariance alone is 0.8 GB at N = 10^4 and 12.8 GB at 4 x 10^4). At 200 x 200 (0.25 m cells) the "
            "circulant embedding is padded once (800 x 800) because beta = 40 cells. OPENBLAS_NUM_THREADS = "
            f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')} (on a loaded machine multi-threaded BLAS can be "
            "far slower than one thread).\n",
            "| grid | N | Rust [ms] | numpy [ms] | numpy, factor cached [ms] | numpy / Rust | cached / Rust |",
            "|---|---|---|---|---|---|---|",
            *rows,
            "",
        ]
    )


if __name__ == "__main__":
    print(run(quick=False))
