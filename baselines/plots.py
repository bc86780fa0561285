"""Figures of an evaluation (matplotlib's object API on the Agg canvas: no pyplot, no global state).

- :func:`plot_series`: a per-step trace (tr P(t|t), ANMSE) against time, one line per policy with its 95 %
  bootstrap band over seeds.
- :func:`plot_trajectories`: one panel per policy on the same seed: the true SNR map (viridis) with the
  threshold contour (white, dotted: unlike robot 0's solid white path), the robot's path (start and end marked;
  a team's record: every robot's, in :data:`ROBOT_COLORS`), the true target path and the base station.

Colours, line styles and the figure canvas are those of :mod:`baselines.style`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from baselines.runner import EpisodeRecord
from baselines.stats import BOOTSTRAP_SEED, N_RESAMPLES, mean_ci
from baselines.style import BASE_STATION, OKABE_ITO, TARGET, curve_style, figure

__all__ = ["plot_series", "plot_trajectories"]

#: Path colours of the robots of a team (robot 0 white, as a single robot), visible on viridis and unlike the
#: target's and the base station's.
ROBOT_COLORS = ("white", OKABE_ITO["sky_blue"], OKABE_ITO["vermillion"], OKABE_ITO["yellow"], OKABE_ITO["black"])

#: Axis labels of the per-step traces.
SERIES_LABELS = {
    "trace_p": r"tr $P(t|t)$ [m$^2$]",
    "anmse": "ANMSE",
    "anmse_realized": "realised ANMSE",
    "received": "packet received",
    "expected_innovation": r"expected innovation tr $E\{I_x\}$ [m$^{-2}$]",
    "realized_innovation": r"realised innovation [m$^{-2}$]",
    "reward": "reward",
}


def plot_series(
    records: Mapping[str, Sequence[EpisodeRecord]],
    key: str = "trace_p",
    title: str = "",
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Any:
    """A figure of trace ``key`` against time: per policy (the mapping's keys) the mean over its episodes and
    the 95 % percentile bootstrap band over seeds. Log scale when every value is positive."""
    fig = figure(7.0, 4.2)
    ax = fig.add_subplot()
    positive = True
    for i, (policy, recs) in enumerate(records.items()):
        if not recs:
            continue
        length = min(r.n_steps for r in recs)
        values = np.stack([np.asarray(getattr(r, key), dtype=np.float64)[:length] for r in recs])
        positive &= bool(np.all(values > 0))
        est = mean_ci(values, n_resamples=n_resamples, seed=seed)
        t = np.arange(1, length + 1)
        style = curve_style(i)
        ax.plot(t, est.mean, **style, linewidth=1.5, label=f"{policy} (n = {len(recs)})")
        ax.fill_between(t, est.low, est.high, color=style["color"], alpha=0.2, linewidth=0)
    if positive:
        ax.set_yscale("log")
    ax.set_xlabel("time step t")
    ax.set_ylabel(SERIES_LABELS.get(key, key) + (" (log scale)" if positive else ""))
    ax.set_title(title or f"{key}: mean and 95 % bootstrap CI over seeds", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, title="policy (band: 95 % CI)", title_fontsize=8)
    return fig


def plot_trajectories(records: Mapping[str, EpisodeRecord], title: str = "") -> Any:
    """One panel per policy (the mapping's keys), every record on the same seed; the world is read from the
    first record that kept it (``Chunk.world_seeds``)."""
    import matplotlib.patheffects as pe
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    worlds = [r.world for r in records.values() if r.world is not None]
    if not worlds:
        raise ValueError("plot_trajectories needs a record that kept its world (Chunk.world_seeds)")
    world = worlds[0]
    n = len(records)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = figure(4.0 * cols + 1.2, 4.3 * rows + 0.8)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    extent = (*world.x, *world.y)
    truth = world.truth_snr_db
    bx, by = world.base_station
    xlim = (min(world.x[0], bx) - 0.5, max(world.x[1], bx) + 0.5)
    ylim = (min(world.y[0], by) - 0.5, max(world.y[1], by) + 0.5)
    stroke = [pe.withStroke(linewidth=3.0, foreground="black")]
    image = None
    for ax, (policy, rec) in zip(axes, records.items(), strict=False):
        image = ax.imshow(truth, origin="lower", extent=extent, cmap="viridis", interpolation="nearest")
        if np.min(truth) < world.threshold_db < np.max(truth):
            ax.contour(
                truth,
                levels=[world.threshold_db],
                colors="white",
                linewidths=1.0,
                linestyles="dotted",
                origin="lower",
                extent=extent,
            )
        for x0, y0, x1, y1 in world.obstacles:
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="0.4", edgecolor="k", hatch="//"))
        if len(rec.target):
            ax.plot(rec.target[:, 0], rec.target[:, 1], "--", color=TARGET, linewidth=1.5, path_effects=stroke)
            ax.plot(*rec.target[-1], "X", color=TARGET, mec="k", markersize=8)
        for k, p in enumerate(rec.robots if rec.robots is not None else rec.positions[None]):
            color = ROBOT_COLORS[k % len(ROBOT_COLORS)]
            ax.plot(p[:, 0], p[:, 1], "-", color=color, linewidth=1.5, path_effects=stroke)
            ax.plot(*p[0], "o", color=color, mec="k", markersize=8)
            ax.plot(*p[-1], "s", color=color, mec="k", markersize=8)
        ax.plot(bx, by, "^", color=BASE_STATION, mec="k", markersize=11, clip_on=False)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(f"{policy}\n(seed {rec.seed}, tr P avg {rec.mean_trace_p:.3g} m$^2$)", fontsize=9)
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.colorbar(image, ax=list(axes[:n]), label="true SNR [dB]", shrink=0.9)
    n_robots = max(len(r.robots) if r.robots is not None else 1 for r in records.values())
    paths = [
        Line2D(
            [],
            [],
            color=ROBOT_COLORS[k % len(ROBOT_COLORS)],
            linewidth=1.5,
            path_effects=stroke,
            label="robot path" if n_robots == 1 else f"robot {k} path",
        )
        for k in range(n_robots)
    ]
    handles = [
        *paths,
        Line2D([], [], marker="o", color="white", mec="k", linestyle="none", markersize=8, label="robot start"),
        Line2D([], [], marker="s", color="white", mec="k", linestyle="none", markersize=8, label="robot end"),
        Line2D([], [], color=TARGET, linestyle="--", path_effects=stroke, label="true target path"),
        Line2D([], [], marker="X", color=TARGET, mec="k", linestyle="none", markersize=8, label="target end"),
        Line2D([], [], marker="^", color=BASE_STATION, mec="k", linestyle="none", markersize=10, label="base station"),
        Line2D([], [], color="white", linewidth=1.0, label=f"threshold {world.threshold_db:g} dB"),
    ]
    if not any(len(r.target) for r in records.values()):
        handles = [h for h in handles if "target" not in h.get_label()]
    legend = fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=8, facecolor="0.75")
    legend.get_frame().set_edgecolor("k")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig
