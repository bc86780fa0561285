"""The paper's figures from the data of :mod:`paper.experiments` (matplotlib's object API on the Agg canvas).

Print-size figures (3.4 in one column, 7 in two columns, 8-9 pt text) in the style of :mod:`baselines.style`
(viridis for the SNR, cividis for the prediction variance, the Okabe-Ito palette with distinct line styles and
markers for the curves), black / light grey for the zero-one map. Every colour bar has a label with its unit and
every marker is in a legend. :func:`save` writes a PNG (200 dpi) and a vector PDF beside it, atomically.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.results import atomic_write
from baselines.runner import EpisodeRecord, World
from baselines.stats import mean_ci
from baselines.style import BASE_STATION, COLORS, LINESTYLES, MARKERS, curve_style, figure
from paper.experiments import Sensitivity

__all__ = [
    "RC",
    "fig2",
    "fig3",
    "fig4",
    "fig5",
    "fig6",
    "fig7",
    "fig8",
    "fig9",
    "fig_beyond",
    "save",
]

#: matplotlib settings of every figure (use with ``matplotlib.rc_context(RC)``).
RC: Mapping[str, Any] = {
    "font.size": 8.5,
    "axes.titlesize": 9,
    "axes.labelsize": 8.5,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "lines.linewidth": 1.4,
    "pdf.fonttype": 42,
    "savefig.dpi": 200,
}
ONE_COLUMN = 3.4
TWO_COLUMNS = 7.0
_CONNECTED_GREY = "0.85"


def save(fig: Any, folder: str | Path, name: str) -> list[Path]:
    """``folder/name.png`` (200 dpi) and ``folder/name.pdf`` (vector), each written atomically."""
    folder = Path(folder)
    out = []
    for fmt in ("png", "pdf"):
        out.append(atomic_write(folder / f"{name}.{fmt}", lambda f, fmt=fmt: fig.savefig(f, format=fmt)))
    return out


def _band(ax: Any, t: np.ndarray, values: np.ndarray, i: int, label: str) -> None:
    est = mean_ci(values)
    style = curve_style(i)
    ax.plot(t, est.mean, **style, label=label)
    ax.fill_between(t, est.low, est.high, color=style["color"], alpha=0.25, linewidth=0)


def _stack(records: Sequence[EpisodeRecord], key: str) -> np.ndarray:
    length = min(r.n_steps for r in records)
    return np.stack([np.asarray(getattr(r, key), dtype=np.float64)[:length] for r in records])


def _extent(world: World) -> tuple[float, float, float, float]:
    return (*world.x, *world.y)


def _frame(ax: Any, world: World) -> None:
    ax.set_xlim(*world.x)
    ax.set_ylim(*world.y)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _base_station(ax: Any, world: World) -> Any:
    return ax.plot(
        *world.base_station,
        "^",
        color=BASE_STATION,
        mec="k",
        markersize=9,
        clip_on=False,
        zorder=5,
        label="base station",
    )[0]


def _zero_one(ax: Any, world: World) -> None:
    from matplotlib.colors import ListedColormap

    connected = (world.truth_snr_db >= world.threshold_db).astype(float)
    ax.imshow(
        connected,
        origin="lower",
        extent=_extent(world),
        cmap=ListedColormap(["black", _CONNECTED_GREY]),
        vmin=0,
        vmax=1,
        interpolation="nearest",
    )


def _connectivity_handles(world: World) -> list[Any]:
    from matplotlib.patches import Patch

    return [
        Patch(facecolor=_CONNECTED_GREY, edgecolor="k", label=f"connected (SNR $\\geq$ {world.threshold_db:g} dB)"),
        Patch(facecolor="black", edgecolor="k", label="disconnected"),
    ]


# --- Fig. 2 ------------------------------------------------------------------------------------------------

_PARAM_LABELS = {
    "alpha": r"$\hat\alpha$ (shadowing power)",
    "beta": r"$\hat\beta$ (decorrelation distance)",
    "k_db": r"$\hat K_{\rm dB}$ (path-loss constant)",
    "n_pl": r"$\hat n_{\rm pl}$ (path-loss exponent)",
}


def fig2(s: Sensitivity) -> Any:
    """ANMSE (left) and ANMSE / ANMSE(exact) (right) against the % error in each parameter, bands: 95 % CIs."""
    fig = figure(TWO_COLUMNS, 3.2)
    ax_abs, ax_rel = fig.subplots(1, 2)
    e = s.errors
    for i, p in enumerate(s.params):
        color, style, marker = COLORS[i], LINESTYLES[i], MARKERS[i]
        for ax, est in ((ax_abs, s.curve(p)), (ax_rel, s.ratio(p))):
            ax.plot(e, est.mean, style, marker=marker, markersize=3.5, color=color, label=_PARAM_LABELS[p])
            ax.fill_between(e, est.low, est.high, color=color, alpha=0.25, linewidth=0)
    n = len(s.seeds)
    ax_abs.set_ylabel("ANMSE")
    ax_abs.set_yscale("log")
    ax_abs.set_title(f"(a) ANMSE, mean and 95 % CI over {n} channels")
    ax_rel.set_ylabel(r"ANMSE / ANMSE(exact parameters)")
    ax_rel.set_yscale("log")
    ax_rel.set_title("(b) relative to the exact parameters (paired)")
    for ax in (ax_abs, ax_rel):
        ax.set_xlabel("estimation error of the parameter [%]")
        ax.axvline(0.0, color="0.5", linewidth=0.8, linestyle=":")
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = ax_abs.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=4, title="perturbed parameter (the others exact)")
    return fig


# --- Figs. 3, 4, 6 -------------------------------------------------------------------------------------------


def fig3(world: World, seed: int, disc_radius: float) -> Any:
    """The zero-one map of the true SNR at the threshold, with the mean path-loss disc for comparison."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    fig = figure(ONE_COLUMN + 0.6, ONE_COLUMN + 0.9)
    ax = fig.add_subplot()
    _zero_one(ax, world)
    ax.add_patch(Circle(world.base_station, disc_radius, fill=False, edgecolor="#56B4E9", linestyle="--", lw=1.2))
    bs = _base_station(ax, world)
    _frame(ax, world)
    ax.set_title(f"Zero-one SNR map at {world.threshold_db:g} dB (seed {seed})")
    disc = Line2D([], [], color="#56B4E9", linestyle="--", label=f"mean path loss = threshold ({disc_radius:.1f} m)")
    handles = [*_connectivity_handles(world), disc, bs]
    fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=7)
    return fig


def _path(ax: Any, positions: np.ndarray, color: str, label: str, marker: str = "o") -> list[Any]:
    import matplotlib.patheffects as pe

    stroke = [pe.withStroke(linewidth=2.6, foreground="white")]
    line = ax.plot(positions[:, 0], positions[:, 1], "-", color=color, lw=1.3, path_effects=stroke, label=label)[0]
    start = ax.plot(*positions[0], marker, mfc="white", mec=color, mew=1.6, markersize=8, zorder=6)[0]
    end = ax.plot(*positions[-1], marker, mfc=color, mec="k", mew=0.8, markersize=8, zorder=6)[0]
    return [line, start, end]


def _marker_handles(color: str, marker: str, what: str) -> list[Any]:
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], marker=marker, mfc="white", mec=color, mew=1.6, ls="none", markersize=7, label=f"{what} start"),
        Line2D([], [], marker=marker, mfc=color, mec="k", mew=0.8, ls="none", markersize=7, label=f"{what} end"),
    ]


def fig4(record: EpisodeRecord, label: str) -> Any:
    """The J_chnl robot's trajectory over the true SNR map, with the prior measurements."""
    from matplotlib.lines import Line2D

    world = record.world
    assert world is not None
    fig = figure(ONE_COLUMN + 0.9, ONE_COLUMN + 1.1)
    ax = fig.add_subplot()
    im = ax.imshow(world.truth_snr_db, origin="lower", extent=_extent(world), cmap="viridis", interpolation="nearest")
    prior = world.prior_measurements
    ax.plot(prior[:, 0], prior[:, 1], "o", mfc="white", mec="k", mew=0.4, markersize=2.6)
    line, *_ = _path(ax, record.positions, COLORS[1], f"{label} path")
    bs = _base_station(ax, world)
    _frame(ax, world)
    fig.colorbar(im, ax=ax, label="true SNR [dB]", shrink=0.8)
    handles = [
        line,
        *_marker_handles(COLORS[1], "o", "robot"),
        Line2D([], [], marker="o", mfc="white", mec="k", mew=0.4, ls="none", markersize=3.5, label="prior measurement"),
        bs,
    ]
    legend = fig.legend(handles=handles, loc="outside lower center", ncols=2, fontsize=7, facecolor="0.8")
    legend.get_frame().set_edgecolor("k")
    ax.set_title(f"{label}, seed {record.seed}, {record.n_steps} steps")
    return fig


def fig6(states: Mapping[int, Mapping[str, Any]], world: World, times: Sequence[int]) -> Any:
    """2 x 2 snapshots of the prediction error variance sigma^2(q) [dB^2] (one colour scale), path so far."""
    from matplotlib.lines import Line2D

    fig = figure(TWO_COLUMNS * 0.85, TWO_COLUMNS * 0.85 * 0.92)
    axes = fig.subplots(2, 2, sharex=True, sharey=True).ravel()
    var = {t: np.asarray(states[t]["std_db"], dtype=np.float64) ** 2 for t in times}
    vmax = max(float(v.max()) for v in var.values())
    im = None
    for ax, t in zip(axes, times, strict=True):
        st = states[t]
        im = ax.imshow(
            var[t], origin="lower", extent=_extent(world), cmap="cividis", vmin=0.0, vmax=vmax, interpolation="nearest"
        )
        traj = np.asarray(st["trajectory"], dtype=np.float64).reshape(-1, 2)
        prior = world.prior_measurements
        ax.plot(prior[:, 0], prior[:, 1], ".", color="white", markersize=2.5)
        ax.plot(traj[:, 0], traj[:, 1], "-", color="#E69F00", lw=1.1)
        ax.plot(*traj[-1], "o", mfc="#E69F00", mec="k", markersize=6)
        _base_station(ax, world)
        _frame(ax, world)
        ax.set_title(f"t = {t}: mean $\\sigma^2$ = {var[t].mean():.2f} dB$^2$")
    for ax in axes[:2]:
        ax.set_xlabel("")
    for ax in axes[1::2]:
        ax.set_ylabel("")
    fig.colorbar(im, ax=list(axes), label=r"prediction error variance $\sigma^2_{\rm dB}(q)$ [dB$^2$]", shrink=0.85)
    handles = [
        Line2D([], [], marker=".", color="white", mec="0.4", ls="none", markersize=7, label="prior measurement"),
        Line2D([], [], color="#E69F00", label="robot path (J_chnl)"),
        Line2D([], [], marker="o", mfc="#E69F00", mec="k", ls="none", markersize=6, label="robot at t"),
        Line2D([], [], marker="^", color=BASE_STATION, mec="k", ls="none", markersize=8, label="base station"),
    ]
    legend = fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=7, facecolor="0.8")
    legend.get_frame().set_edgecolor("k")
    return fig


# --- Figs. 5, 8 ------------------------------------------------------------------------------------------------


def fig5(groups: Mapping[str, Sequence[EpisodeRecord]], labels: Mapping[str, str]) -> Any:
    """ANMSE (the paper's, from the predictor's variance) and the realised ANMSE against time, bands: 95 % CIs."""
    fig = figure(TWO_COLUMNS, 2.9)
    ax_var, ax_real = fig.subplots(1, 2, sharex=True)
    for i, (policy, recs) in enumerate(groups.items()):
        label = f"{labels.get(policy, policy)} (n = {len(recs)})"
        for ax, key in ((ax_var, "anmse"), (ax_real, "anmse_realized")):
            values = _stack(recs, key)
            _band(ax, np.arange(1, values.shape[1] + 1), values, i, label)
    ax_var.set_ylabel(r"ANMSE $= \int \sigma^2_{\rm dB}\,dA \,/ \int \Upsilon^2_{\rm dB}\,dA$")
    ax_var.set_title("(a) ANMSE of the prediction variance (paper)")
    ax_real.set_ylabel(r"realised ANMSE $= \int (\hat\Upsilon-\Upsilon)^2 dA \,/ \int \Upsilon^2 dA$")
    ax_real.set_title("(b) realised squared error against the truth")
    for ax in (ax_var, ax_real):
        ax.set_yscale("log")
        ax.set_xlabel("time step t")
        ax.grid(True, which="both", alpha=0.3)
    ax_var.legend(title="policy (band: 95 % CI over seeds)", title_fontsize=7)
    return fig


def fig8(groups: Mapping[str, Sequence[EpisodeRecord]], labels: Mapping[str, str]) -> Any:
    """tr E{P(t|t)} at the base station and the packet delivery probability against time, bands: 95 % CIs."""
    fig = figure(TWO_COLUMNS, 2.8)
    ax_p, ax_r = fig.subplots(1, 2, sharex=True)
    for i, (policy, recs) in enumerate(groups.items()):
        label = f"{labels.get(policy, policy)} (n = {len(recs)})"
        values = _stack(recs, "trace_p")
        t = np.arange(1, values.shape[1] + 1)
        _band(ax_p, t, values, i, label)
        _band(ax_r, t, _stack(recs, "received"), i, label)
    ax_p.set_yscale("log")
    ax_p.set_ylabel(r"tr $E\{P_x(t|t)\}$ [m$^2$]")
    ax_p.set_title("(a) trace of the mean error covariance")
    ax_r.set_ylabel(r"P(packet received at t)")
    ax_r.set_ylim(-0.02, 1.02)
    ax_r.set_title("(b) packet delivery probability")
    for ax in (ax_p, ax_r):
        ax.set_xlabel("time step t")
        ax.grid(True, which="both", alpha=0.3)
    ax_p.legend(title="policy (band: 95 % CI over channels)", title_fontsize=7)
    return fig


# --- Figs. 7, 9 ------------------------------------------------------------------------------------------------


def _zoom(ax: Any, rec: EpisodeRecord, half: float = 7.0) -> None:
    """An inset (lower right) of the +-``half`` m around the target's mean position."""
    world = rec.world
    assert world is not None
    centre = rec.target.mean(axis=0)
    inset = ax.inset_axes((0.6, 0.02, 0.38, 0.38))
    _zero_one(inset, world)
    inset.plot(rec.target[:, 0], rec.target[:, 1], "-", color="#E69F00", lw=1.0)
    inset.plot(*rec.target[-1], "s", mfc="#E69F00", mec="k", markersize=5)
    inset.plot(rec.positions[:, 0], rec.positions[:, 1], "-", color=COLORS[0], lw=1.0)
    inset.plot(*rec.positions[-1], "o", mfc=COLORS[0], mec="k", markersize=5)
    inset.set_xlim(centre[0] - half, centre[0] + half)
    inset.set_ylim(centre[1] - half, centre[1] + half)
    inset.set_xticks([])
    inset.set_yticks([])
    for spine in inset.spines.values():
        spine.set_edgecolor("#56B4E9")
        spine.set_linewidth(1.2)
    ax.indicate_inset_zoom(inset, edgecolor="#56B4E9", alpha=1.0)


def fig7(records: Mapping[str, EpisodeRecord], titles: Mapping[str, str]) -> Any:
    """Robot and target trajectories over the zero-one map of each record's world, one panel per record."""
    from matplotlib.lines import Line2D

    n = len(records)
    fig = figure(TWO_COLUMNS if n > 1 else ONE_COLUMN + 0.6, 3.5 if n > 2 else 4.1)
    axes = np.atleast_1d(fig.subplots(1, n, sharey=True)).ravel()
    world = None
    for ax, (key, rec) in zip(axes, records.items(), strict=True):
        world = rec.world
        assert world is not None, "fig7 needs records that kept their world"
        _zero_one(ax, world)
        _path(ax, rec.target, "#E69F00", "target", marker="s")
        _path(ax, rec.positions, COLORS[0], "robot", marker="o")
        _base_station(ax, world)
        _frame(ax, world)
        ax.set_title(
            f"{titles.get(key, key)}\nseed {rec.seed}, {rec.delivery_ratio:.0%} of packets delivered,\n"
            f"mean tr P {rec.mean_trace_p:.2g} m$^2$",
            fontsize=7.5,
        )
        _zoom(ax, rec)
    for ax in axes[1:]:
        ax.set_ylabel("")
    assert world is not None
    handles = [
        Line2D([], [], color=COLORS[0], label="robot path"),
        *_marker_handles(COLORS[0], "o", "robot"),
        Line2D([], [], color="#E69F00", label="true target path"),
        *_marker_handles("#E69F00", "s", "target"),
        Line2D([], [], marker="^", color=BASE_STATION, mec="k", ls="none", markersize=8, label="base station"),
        *_connectivity_handles(world),
    ]
    legend = fig.legend(handles=handles, loc="outside lower center", ncols=5, fontsize=7, facecolor="0.7")
    legend.get_frame().set_edgecolor("k")
    return fig


def fig9(records: Mapping[str, EpisodeRecord], labels: Mapping[str, str]) -> Any:
    """tr I_x(t) (the realised information innovation, log scale) for one run, one panel per policy; the dropped
    packets (tr I_x = 0) as ticks on the time axis."""
    fig = figure(TWO_COLUMNS, 3.8)
    axes = np.atleast_1d(fig.subplots(len(records), 1, sharex=True, sharey=True)).ravel()
    for i, (ax, (policy, rec)) in enumerate(zip(axes, records.items(), strict=True)):
        t = np.arange(1, rec.n_steps + 1)
        color = COLORS[i % len(COLORS)]
        dropped = ~rec.received
        received = np.where(dropped, np.nan, rec.realized_innovation)
        ax.plot(t, received, ".-", color=color, lw=0.9, markersize=2.5, label=r"tr $I_x(t)$, packet received")
        ax.plot(
            t[dropped],
            np.zeros(int(dropped.sum())),
            "|",
            color="#D55E00",
            markersize=9,
            mew=1.0,
            transform=ax.get_xaxis_transform(),
            clip_on=False,
            label=f"packet dropped, tr $I_x$ = 0 ({int(dropped.sum())} of {rec.n_steps})",
        )
        ax.set_yscale("log")
        ax.set_ylabel(r"tr $I_x(t)$ [m$^{-2}$]")
        ax.set_title(f"{labels.get(policy, policy)} (seed {rec.seed})", loc="left")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper right", ncols=2)
    top = max(
        float(np.nanmax(np.where(r.received, r.realized_innovation, np.nan), initial=1.0)) for r in records.values()
    )
    axes[0].set_ylim(top=top * 40.0)  # room for the legends above the curves
    axes[-1].set_xlabel("time step t")
    return fig


# --- beyond the paper --------------------------------------------------------------------------------------------


def fig_beyond(learning: Mapping[str, Sequence[EpisodeRecord]], tracking: Mapping[str, Sequence[EpisodeRecord]]) -> Any:
    """The same planners with estimated parameters: realised ANMSE (J_chnl) and tr P (J_tgt) against time."""
    fig = figure(TWO_COLUMNS, 3.5)  # 2.9 for the panels, the rest for the legend below them
    ax_a, ax_p = fig.subplots(1, 2, sharex=True)
    for i, (variant, recs) in enumerate(learning.items()):
        values = _stack(recs, "anmse_realized")
        _band(ax_a, np.arange(1, values.shape[1] + 1), values, i, f"{variant} (n = {len(recs)})")
    for i, (variant, recs) in enumerate(tracking.items()):
        values = _stack(recs, "trace_p")
        _band(ax_p, np.arange(1, values.shape[1] + 1), values, i, f"{variant} (n = {len(recs)})")
    ax_a.set_ylabel("realised ANMSE")
    ax_a.set_title("(a) J_chnl, paper_learning")
    ax_p.set_ylabel(r"tr $E\{P_x(t|t)\}$ [m$^2$]")
    ax_p.set_title("(b) J_tgt, paper_tracking")
    for ax in (ax_a, ax_p):
        ax.set_yscale("log")
        ax.set_xlabel("time step t")
        ax.grid(True, which="both", alpha=0.3)
    # Outside the panels, below them: inside (a) it covered the curve of the most estimated parameters.
    fig.legend(
        *ax_a.get_legend_handles_labels(),
        title="predictor's knowledge (both panels)",
        title_fontsize=7,
        loc="outside lower center",
        ncols=2,
    )
    return fig
