"""The main job on the default scenario: learn a radio map from 1 % of it.

Simulates the channel of the paper's learning scenario (Sec. III-A: path loss + exponentially
correlated shadowing + Rician multipath), gives the predictor 1 % of the cells as
measurements, estimates theta, alpha and beta from them, predicts the SNR mean (Eq. 7) and
variance (Eq. 10) everywhere, and writes one PNG with truth / predicted mean / predicted std /
connection probability. Prints the prediction error.

Usage::

    python -m commaware.demo [--seed 0] [--fraction 0.01] [--out demo.png]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import commaware as ca
from commaware import scenarios

#: The default scenario: the paper's learning scenario (Sec. III-A), as the Rust core defines it.
SCENARIO = scenarios.PRESETS["paper_learning"]
BASE_STATION = SCENARIO["base_station"]
THRESHOLD_DB = SCENARIO["threshold_db"]


def run(seed: int = 0, fraction: float | None = None, out: str | None = "demo.png") -> dict[str, float]:
    """Runs the demo and returns the error metrics (also printed).

    Args:
        seed: seed of the simulated channel and of the measurement positions.
        fraction: fraction of the cells measured (default: the scenario's prior fraction, 1 %).
        out: PNG path, or None for no plot.
    """
    sc = SCENARIO
    fraction = sc["prior_fraction"] if fraction is None else fraction
    ws = ca.Workspace(sc["x"], sc["y"], sc["resolution"], list(sc["obstacles"]))
    params = ca.ChannelParams(
        k_db=sc["k_db"],
        n_pl=sc["n_pl"],
        alpha=sc["alpha"],
        beta=sc["beta"],
        fading=sc["fading"],
        rician_k=sc["rician_k"],
    )
    truth = ca.simulate_channel(ws, BASE_STATION, params, seed=seed)
    grid = ws.grid_points()
    rng = np.random.default_rng(seed)
    k = max(3, round(fraction * len(grid)))
    X = grid[rng.choice(len(grid), size=k, replace=False)]
    y = truth.at(X)

    t0 = time.perf_counter()
    pred = ca.ChannelPredictor(BASE_STATION, noise_var=params.multipath_db_var)
    pred.fit(X, y)
    pred.set_belief_grid(ws)
    mean, var = pred.belief_maps()
    p_conn = pred.connection_probability(grid, THRESHOLD_DB).reshape(ws.shape)
    elapsed = time.perf_counter() - t0

    snr = truth.snr_db
    err = mean - snr
    std = np.sqrt(var)
    metrics = {
        "k": float(k),
        "rmse_db": float(np.sqrt(np.mean(err**2))),
        "rmse_vs_pathloss_plus_shadowing_db": float(
            np.sqrt(np.mean((mean - truth.path_loss_db - truth.shadowing_db) ** 2))
        ),
        "nmse": float(np.sum(err**2) / np.sum(snr**2)),
        "anmse_predicted": float(np.sum(var) / np.sum(snr**2)),
        "mean_pred_std_db": float(np.mean(std)),
        "coverage_95": float(np.mean(np.abs(err) <= 1.96 * np.sqrt(var + params.multipath_db_var))),
        "link_accuracy": float(np.mean((p_conn >= 0.5) == (snr >= THRESHOLD_DB))),
        "fit_predict_s": elapsed,
    }
    print(f"scenario: paper_learning, {ws.shape[0]}x{ws.shape[1]} cells, {k} measurements ({100 * fraction:g} %)")
    print(
        f"estimated theta = [{pred.theta_[0]:.2f}, {pred.theta_[1]:.3f}] (true [{params.k_db}, {params.n_pl}]), "
        f"alpha = {pred.alpha_:.2f} dB^2 (true {params.alpha}), beta = {pred.beta_:.2f} m (true {params.beta})"
    )
    print(
        f"prediction RMSE {metrics['rmse_db']:.2f} dB against the true SNR "
        f"({metrics['rmse_vs_pathloss_plus_shadowing_db']:.2f} dB against path loss + shadowing; "
        f"multipath std {np.sqrt(params.multipath_db_var):.2f} dB is unpredictable), NMSE {metrics['nmse']:.2e}"
    )
    print(
        f"mean predicted std {metrics['mean_pred_std_db']:.2f} dB, 95 % interval coverage "
        f"{100 * metrics['coverage_95']:.1f} %, connectivity map accuracy {100 * metrics['link_accuracy']:.1f} %, "
        f"fit + predict {1e3 * elapsed:.0f} ms"
    )
    if out:
        plot(ws, truth, mean, std, p_conn, X, out)
        print(f"wrote {out}")
    return metrics


def plot(ws, truth, mean, std, p_conn, X, out: str) -> None:
    """Truth / predicted mean / predicted std / connection probability, one PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    extent = (*ws.x, *ws.y)
    fig, axes = plt.subplots(2, 2, figsize=(11, 9.5), constrained_layout=True)
    vmin, vmax = np.percentile(truth.snr_db, [1, 99])
    panels = [
        (truth.snr_db, "true SNR [dB]", "viridis", (vmin, vmax)),
        (mean, "predicted mean SNR [dB] (Eq. 7)", "viridis", (vmin, vmax)),
        (std, "predicted std [dB] (Eq. 10)", "magma", (None, None)),
        (p_conn, f"P(SNR >= {THRESHOLD_DB:g} dB) = Q((T - mean)/std)", "RdYlGn", (0.0, 1.0)),
    ]
    for ax, (img, title, cmap, (lo, hi)) in zip(axes.flat, panels, strict=True):
        im = ax.imshow(img, origin="lower", extent=extent, cmap=cmap, vmin=lo, vmax=hi)
        fig.colorbar(im, ax=ax, shrink=0.85)
        if title.startswith(("true", "predicted mean")):
            ax.contour(img, levels=[THRESHOLD_DB], origin="lower", extent=extent, colors="w", linewidths=1.0)
        ax.plot(*BASE_STATION, marker="^", color="red", markersize=10, markeredgecolor="k")
        ax.scatter(X[:, 0], X[:, 1], s=6, c="k", marker=".")
        ax.set_title(title)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    fig.suptitle(
        f"commaware demo: {len(X)} measurements, white contour = {THRESHOLD_DB:g} dB threshold, red = base station"
    )
    fig.savefig(out, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fraction", type=float, default=None, help="fraction of the cells measured (default 1 %%)")
    parser.add_argument("--out", default="demo.png", help="PNG to write ('' for none)")
    args = parser.parse_args()
    run(args.seed, args.fraction, args.out or None)


if __name__ == "__main__":
    main()
