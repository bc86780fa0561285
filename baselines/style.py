"""The figure style of every package (``baselines``, ``paper``, ``benchmarks``): one palette, one figure helper.

Figures use matplotlib's object API on the Agg canvas (:func:`figure`: no pyplot, no global state, constrained
layout) and are written with :func:`baselines.results.write_figure` (atomically). Curves take the Okabe-Ito
palette (colour-blind safe) in the order of :data:`COLORS` with the line styles of :data:`LINESTYLES`
(:func:`curve_style`) and the markers of :data:`MARKERS`; recurring objects have one colour each
(:data:`BASE_STATION`, :data:`TARGET`). Maps: viridis for the SNR, cividis for the prediction variance.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["BASE_STATION", "COLORS", "LINESTYLES", "MARKERS", "OKABE_ITO", "TARGET", "curve_style", "figure"]

#: The Okabe-Ito palette by name.
OKABE_ITO: Mapping[str, str] = {
    "black": "#000000",
    "orange": "#E69F00",
    "sky_blue": "#56B4E9",
    "bluish_green": "#009E73",
    "yellow": "#F0E442",
    "blue": "#0072B2",
    "vermillion": "#D55E00",
    "reddish_purple": "#CC79A7",
}
#: Curve colours in the order they are used (the yellow, hard to see on white, is left out).
COLORS = tuple(
    OKABE_ITO[name] for name in ("blue", "vermillion", "bluish_green", "reddish_purple", "orange", "sky_blue", "black")
)
#: Line styles, cycled with the colours (:func:`curve_style`).
LINESTYLES = ("-", "--", "-.", ":")
#: Markers of curves with points.
MARKERS = ("o", "s", "^", "D", "v", "P")
#: The base station's marker colour.
BASE_STATION = OKABE_ITO["reddish_purple"]
#: The true target's path colour.
TARGET = OKABE_ITO["orange"]


def curve_style(i: int) -> dict[str, str]:
    """``color`` and ``linestyle`` of the ``i``-th curve of a panel (distinct for the first 28)."""
    return {"color": COLORS[i % len(COLORS)], "linestyle": LINESTYLES[i % len(LINESTYLES)]}


def figure(width: float, height: float) -> Any:
    """A matplotlib ``Figure`` of ``width`` x ``height`` inches on the Agg canvas, constrained layout."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig
