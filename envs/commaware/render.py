"""Rendering of an environment state (matplotlib, imported lazily: only when a frame is drawn).

One figure, four panels over the workspace:

1. the true SNR [dB] with the threshold contour (the connected region), the robot's trajectory (a team's
   state, with ``trajectories``: every robot's, robot k > 0 in its own colour),
   the base station, the true target and the base station's estimate with its 2-sigma
   covariance ellipse;
2. the predicted SNR [dB] (Eq. 7) with the predicted threshold contour and the measurements;
3. the prediction standard deviation [dB] (Eq. 10 / 11);
4. the connection probability Q((T - Y^) / sigma).

Obstacles are hatched in every panel. ``rgb_array`` returns a uint8 (H, W, 3) array of constant
size (so ``gymnasium.wrappers.RecordVideo`` can encode it); ``human`` shows the figure in a window.

Speed (a video is hundreds of frames): the figure, axes, colour bars and every artist are built once
(with a fixed layout, so the panels keep their pixels); the static parts (truth image, its threshold
contour, colour bars, ticks, titles) are drawn once per episode (a new episode: ``t`` went back or the
truth changed), and each frame only updates the other artists' data. In ``rgb_array`` mode those are
``animated``: the static figure is drawn once into a saved background, and a frame restores it and
draws just them over it (blitting); ``human`` mode draws the whole figure. The colour scales are fixed
for an episode (so frames are comparable): they start at the first frame's range, rounded outwards,
and only widen (with a full redraw) when the data leaves them; the std scale starts at 0. The
threshold contours are computed by contourpy (the predicted one on the coarse belief grid, as before)
and drawn as one line each.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

FIGSIZE_IN = (8.0, 7.0)
DPI = 80
#: A fixed layout (``Figure.subplots_adjust``), so that every frame and episode puts the panels at the same
#: pixels and no frame pays for ``tight_layout``; room for the titles, tick labels and colour bars.
LAYOUT = {"left": 0.06, "right": 0.925, "bottom": 0.045, "top": 0.915, "wspace": 0.32, "hspace": 0.2}

#: Path and marker colours of a team's robots 1, 2, ... (robot 0 is drawn as a single robot): Okabe-Ito.
_TEAM_COLORS = ("#E69F00", "#56B4E9", "#009E73", "#CC79A7", "#0072B2", "#D55E00", "#F0E442")
_TITLES = ("true SNR [dB]", "predicted SNR [dB]", "prediction std [dB]", "connection probability")
_CMAPS = ("viridis", "viridis", "magma", "RdYlGn")


def _nice_step(span: float) -> float:
    """A round step (1, 2 or 5 times a power of ten) of about a twentieth of ``span``."""
    if not math.isfinite(span) or span <= 0.0:
        return 1.0
    raw = span / 20.0
    p = 10.0 ** math.floor(math.log10(raw))
    return next(m * p for m in (1.0, 2.0, 5.0, 10.0) if m * p >= raw)


def _widen(lim: tuple[float, float] | None, lo: float, hi: float, zero_floor: bool = False) -> tuple[float, float]:
    """``lim`` widened (never narrowed) to hold [lo, hi], the new ends rounded outwards to a nice step."""
    if zero_floor:
        lo = 0.0
    if lim is not None and lim[0] <= lo and hi <= lim[1]:
        return lim
    if lim is not None:
        lo, hi = min(lo, lim[0]), max(hi, lim[1])
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    step = _nice_step(hi - lo)
    return (math.floor(lo / step) * step, math.ceil(hi / step) * step)


def _cell_centres(bounds: tuple[float, float], n: int) -> np.ndarray:
    """The centres of ``n`` equal cells over ``bounds`` (where ``imshow(extent=...)`` puts the pixels)."""
    lo, hi = bounds
    return lo + (np.arange(n) + 0.5) * ((hi - lo) / n)


def _contour_xy(img: np.ndarray, x: tuple[float, float], y: tuple[float, float], level: float) -> np.ndarray:
    """The ``level`` contour of ``img`` (rows = y) as an (n, 2) polyline, pieces separated by NaN rows."""
    import contourpy

    ny, nx = img.shape
    if ny < 2 or nx < 2:
        return np.empty((0, 2))
    gen = contourpy.contour_generator(
        _cell_centres(x, nx), _cell_centres(y, ny), img, line_type=contourpy.LineType.ChunkCombinedNan
    )
    chunks = [c for c in gen.lines(level)[0] if c is not None]
    return np.concatenate(chunks) if chunks else np.empty((0, 2))


class Renderer:
    """Draws render states (``Sim.render_state()``) into one reused figure."""

    def __init__(self, mode: str, fps: int):
        if mode == "rgb_array":
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            self._fig = Figure(figsize=FIGSIZE_IN, dpi=DPI)
            FigureCanvasAgg(self._fig)
            self._plt = None
        else:
            import matplotlib.pyplot as plt  # the user's interactive backend

            self._plt = plt
            self._fig = plt.figure(figsize=FIGSIZE_IN, dpi=DPI)
            plt.ion()
        self._mode = mode
        self._blit = mode == "rgb_array"
        self._fps = fps
        self._structure: tuple[Any, ...] | None = None  # what the artists were built for
        self._truth: np.ndarray | None = None  # the episode's truth (a changed one is a new episode)
        self._t = -1
        self._snr_lim: tuple[float, float] | None = None
        self._std_lim: tuple[float, float] | None = None
        self._background: Any = None

    # --- building (once per renderer) and the static parts (once per episode) ---------------------

    @staticmethod
    def _structure_of(s: dict[str, Any]) -> tuple[Any, ...]:
        maps = tuple(np.shape(s[k]) for k in ("truth_snr_db", "mean_db", "std_db", "p_connect"))
        robots = len(s["trajectories"]) if "trajectories" in s else 1
        return (maps, tuple(s["x"]), tuple(s["y"]), tuple(map(tuple, s["obstacles"])), tuple(s["base_station"]), robots)

    def _build(self, s: dict[str, Any]) -> None:
        """Creates every artist for the state's workspace, obstacles, base station and map shapes."""
        from matplotlib.patches import Ellipse, Rectangle

        fig = self._fig
        fig.clear()
        fig.subplots_adjust(**LAYOUT)
        axes = fig.subplots(2, 2).ravel()
        extent = (*s["x"], *s["y"])
        anim = self._blit
        self._axes = list(axes)
        self._images = []
        self._dynamic: list[list[Any]] = []  # per panel, in drawing order (over the image)
        self._trajs, self._starts, self._robots, self._targets, self._ellipses = [], [], [], [], []
        maps = (s["truth_snr_db"], s["mean_db"], s["std_db"], s["p_connect"])
        for i, (ax, img) in enumerate(zip(axes, maps, strict=True)):
            im = ax.imshow(
                img, origin="lower", extent=extent, cmap=_CMAPS[i], interpolation="nearest", animated=anim and i > 0
            )
            if i == 3:
                im.set_clim(0.0, 1.0)
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
            self._images.append(im)
            dyn: list[Any] = []
            # The drawing order is the old one (matplotlib's zorder): obstacles, ellipse, contour, lines.
            for x0, y0, x1, y1 in s["obstacles"]:
                r = Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="0.3", edgecolor="k", hatch="//")
                ax.add_patch(r)
                if i > 0:  # over the truth image they are drawn once per episode (as its contour)
                    r.set_animated(anim)
                    dyn.append(r)
            ellipse = Ellipse((0.0, 0.0), 0.0, 0.0, fill=False, edgecolor="m", linewidth=1.2, animated=anim)
            ellipse.set_visible(False)
            dyn.append(ax.add_patch(ellipse))
            self._ellipses.append(ellipse)
            # The threshold contour: i = 0 the truth's (once per episode), i = 1 the prediction's (every frame).
            if i == 0:
                (self._truth_contour,) = ax.plot([], [], "-", color="w", linewidth=1.0)
            elif i == 1:
                (self._mean_contour,) = ax.plot([], [], "-", color="w", linewidth=1.0, animated=anim)
                dyn.append(self._mean_contour)
            trajs, starts, robots = [], [], []
            for k in range(self._structure_of(s)[-1]):  # robot k > 0 of a team: its own colour
                line = ("w" if i < 2 else "c") if k == 0 else _TEAM_COLORS[(k - 1) % len(_TEAM_COLORS)]
                (traj,) = ax.plot([], [], "-", color=line, linewidth=1.0, animated=anim)
                (start,) = ax.plot([], [], "o", mfc="none", mec="w" if k == 0 else line, markersize=6, animated=anim)
                (robot,) = ax.plot([], [], "o", color="r" if k == 0 else line, markersize=6, animated=anim)
                trajs.append(traj)
                starts.append(start)
                robots.append(robot)
            (bs,) = ax.plot(*s["base_station"], "^", color="orange", markersize=9, clip_on=False, animated=anim)
            (target,) = ax.plot([], [], "s", color="m", markersize=6, animated=anim, visible=False)
            dyn += [trajs[0], starts[0], robots[0], bs, target, *trajs[1:], *starts[1:], *robots[1:]]
            self._trajs.append(trajs)
            self._starts.append(starts)
            self._robots.append(robots)
            self._targets.append(target)
            if i == 1:
                (self._meas,) = ax.plot([], [], ".", color="k", markersize=2, animated=anim)
                dyn.append(self._meas)
            ax.set_xlim(*s["x"])
            ax.set_ylim(*s["y"])
            ax.set_title(_TITLES[i], fontsize=9)
            ax.tick_params(labelsize=7)
            self._dynamic.append(dyn)
        self._suptitle = fig.suptitle("", fontsize=10, animated=anim)
        self._structure = self._structure_of(s)

    def _new_episode(self, s: dict[str, Any]) -> None:
        """Sets the static parts (the truth, its contour, the colour scales) for a new episode."""
        truth = np.array(s["truth_snr_db"], dtype=float)
        self._truth = truth
        self._truth_range = (float(truth.min()), float(truth.max()))
        self._images[0].set_data(truth)
        self._truth_contour.set_data(*_contour_xy(truth, s["x"], s["y"], s["threshold_db"]).T)
        self._snr_lim = self._std_lim = None
        self._set_limits(s)
        self._update(s)

    def _set_limits(self, s: dict[str, Any]) -> bool:
        """Widens the colour scales to hold this state's maps; returns whether one changed."""
        mean, std = s["mean_db"], s["std_db"]
        lo, hi = self._truth_range
        snr = _widen(self._snr_lim, min(lo, float(np.min(mean))), max(hi, float(np.max(mean))))
        std_lim = _widen(self._std_lim, 0.0, float(np.max(std)), zero_floor=True)
        changed = (snr, std_lim) != (self._snr_lim, self._std_lim)
        if changed:
            self._snr_lim, self._std_lim = snr, std_lim
            self._images[0].set_clim(*snr)
            self._images[1].set_clim(*snr)
            self._images[2].set_clim(*std_lim)
        return changed

    # --- every frame -------------------------------------------------------------------------------

    def _update(self, s: dict[str, Any]) -> None:
        """Puts this state's data into the artists that change during an episode."""
        self._images[1].set_data(s["mean_db"])
        self._images[2].set_data(s["std_db"])
        self._images[3].set_data(s["p_connect"])
        self._mean_contour.set_data(*_contour_xy(np.asarray(s["mean_db"]), s["x"], s["y"], s["threshold_db"]).T)
        trajs = np.asarray(s["trajectories"]) if "trajectories" in s else np.asarray(s["trajectory"])[None]
        has_target = bool(s["has_target"])
        if has_target:
            mean, cov = np.asarray(s["target_estimate"]), np.asarray(s["target_cov"])
            vals, vecs = np.linalg.eigh(cov)
            angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
            w, h = 4.0 * np.sqrt(np.maximum(vals[::-1], 0.0))  # 2-sigma ellipse
        for i in range(4):
            for traj, line, start, robot in zip(trajs, self._trajs[i], self._starts[i], self._robots[i], strict=True):
                line.set_data(traj[:, 0], traj[:, 1])
                start.set_data(traj[:1, 0], traj[:1, 1])
                robot.set_data(traj[-1:, 0], traj[-1:, 1])
            self._targets[i].set_visible(has_target)
            self._ellipses[i].set_visible(has_target)
            if has_target:
                self._targets[i].set_data([s["target"][0]], [s["target"][1]])
                e = self._ellipses[i]
                e.set_center((float(mean[0]), float(mean[1])))
                e.set_width(float(w))
                e.set_height(float(h))
                e.set_angle(angle)
        m = np.asarray(s["measurements"]).reshape(-1, 2)
        self._meas.set_data(m[:, 0], m[:, 1])
        self._suptitle.set_text(f"{s['task']}  t = {s['t']}  k = {len(m)}")

    def draw(self, s: dict[str, Any]) -> np.ndarray | None:
        """Draws state ``s``; returns the frame for ``rgb_array``, ``None`` for ``human``."""
        t = int(s["t"])
        if self._structure != self._structure_of(s):
            self._build(s)
            self._truth = None
        if self._truth is None or t < self._t or not np.array_equal(s["truth_snr_db"], self._truth):
            self._new_episode(s)
            full = True
        else:
            full = self._set_limits(s)
            self._update(s)
        self._t = t
        fig = self._fig
        if not self._blit:
            assert self._plt is not None
            fig.canvas.draw_idle()
            self._plt.pause(1.0 / self._fps)
            return None
        canvas = fig.canvas
        if full or self._background is None:
            canvas.draw()  # everything but the animated artists
            self._background = canvas.copy_from_bbox(fig.bbox)
        else:
            canvas.restore_region(self._background)
        for i, ax in enumerate(self._axes):
            if i > 0:
                ax.draw_artist(self._images[i])
            for a in self._dynamic[i]:
                ax.draw_artist(a)
            if i > 0:  # the image covered the spines' inner half (spines are drawn over lines, zorder 2.5)
                for spine in ax.spines.values():
                    ax.draw_artist(spine)
        fig.draw_artist(self._suptitle)
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()

    def panel_boxes(self) -> list[tuple[int, int, int, int]]:
        """Where the four panels' maps lie in the frames (the workspace spans each exactly): one
        ``(row0, row1, col0, col1)`` per panel, in the order above, as of the last ``draw``."""
        height = round(self._fig.bbox.height)
        boxes = []
        for ax in self._axes:
            b = ax.bbox  # display pixels, origin at the bottom left
            boxes.append((height - round(b.y1), height - round(b.y0), round(b.x0), round(b.x1)))
        return boxes

    def close(self) -> None:
        """Closes the window (``human``)."""
        if self._plt is not None:
            self._plt.close(self._fig)
