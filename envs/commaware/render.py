"""Rendering of an environment state (matplotlib, imported lazily: only when a frame is drawn).

One figure, four panels over the workspace:

1. the true SNR [dB] with the threshold contour (the connected region), the robot's trajectory,
   the base station, the true target and the base station's estimate with its 2-sigma
   covariance ellipse;
2. the predicted SNR [dB] (Eq. 7) with the predicted threshold contour and the measurements;
3. the prediction standard deviation [dB] (Eq. 10 / 11);
4. the connection probability Q((T - Y^) / sigma).

Obstacles are hatched in every panel. ``rgb_array`` returns a uint8 (H, W, 3) array of constant
size (so ``gymnasium.wrappers.RecordVideo`` can encode it); ``human`` shows the figure in a window.
"""

from __future__ import annotations

from typing import Any

import numpy as np

FIGSIZE_IN = (8.0, 7.0)
DPI = 80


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
        self._fps = fps

    def draw(self, s: dict[str, Any]) -> np.ndarray | None:
        """Draws state ``s``; returns the frame for ``rgb_array``, ``None`` for ``human``."""
        from matplotlib.patches import Ellipse, Rectangle

        fig = self._fig
        fig.clear()
        axes = fig.subplots(2, 2)
        extent = (*s["x"], *s["y"])
        t = s["threshold_db"]
        panels = [
            (axes[0, 0], s["truth_snr_db"], "true SNR [dB]", "viridis", None),
            (axes[0, 1], s["mean_db"], "predicted SNR [dB]", "viridis", None),
            (axes[1, 0], s["std_db"], "prediction std [dB]", "magma", None),
            (axes[1, 1], s["p_connect"], "connection probability", "RdYlGn", (0.0, 1.0)),
        ]
        vmin = float(min(np.min(s["truth_snr_db"]), np.min(s["mean_db"])))
        vmax = float(max(np.max(s["truth_snr_db"]), np.max(s["mean_db"])))
        for i, (ax, img, title, cmap, lim) in enumerate(panels):
            lo, hi = lim if lim is not None else ((vmin, vmax) if i < 2 else (None, None))
            im = ax.imshow(img, origin="lower", extent=extent, cmap=cmap, vmin=lo, vmax=hi, interpolation="nearest")
            fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
            if i < 2 and np.min(img) < t < np.max(img):
                ax.contour(img, levels=[t], colors="white", linewidths=1.0, origin="lower", extent=extent)
            for x0, y0, x1, y1 in s["obstacles"]:
                ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor="0.3", edgecolor="k", hatch="//"))
            traj = s["trajectory"]
            ax.plot(traj[:, 0], traj[:, 1], "-", color="w" if i < 2 else "c", linewidth=1.0)
            ax.plot(traj[0, 0], traj[0, 1], "o", mfc="none", mec="w", markersize=6)
            ax.plot(traj[-1, 0], traj[-1, 1], "o", color="r", markersize=6)
            ax.plot(*s["base_station"], "^", color="orange", markersize=9, clip_on=False)
            if s["has_target"]:
                ax.plot(*s["target"], "s", color="m", markersize=6)
                mean, cov = s["target_estimate"], s["target_cov"]
                vals, vecs = np.linalg.eigh(cov)
                angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
                w, h = 4.0 * np.sqrt(np.maximum(vals[::-1], 0.0))  # 2-sigma ellipse
                ax.add_patch(Ellipse(mean, w, h, angle=angle, fill=False, edgecolor="m", linewidth=1.2))
            if i == 1:
                m = s["measurements"]
                ax.plot(m[:, 0], m[:, 1], ".", color="k", markersize=2)
            ax.set_xlim(*s["x"])
            ax.set_ylim(*s["y"])
            ax.set_title(title, fontsize=9)
            ax.tick_params(labelsize=7)
        fig.suptitle(f"{s['task']}  t = {s['t']}  k = {len(s['measurements'])}", fontsize=10)
        fig.tight_layout()
        if self._mode == "rgb_array":
            fig.canvas.draw()
            return np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
        assert self._plt is not None
        fig.canvas.draw_idle()
        self._plt.pause(1.0 / self._fps)
        return None

    def close(self) -> None:
        """Closes the window (``human``)."""
        if self._plt is not None:
            self._plt.close(self._fig)
