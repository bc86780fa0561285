"""``python -m train.curves DIR [DIR ...] --out FILE.png``: the validation learning curves of ``train.ppo`` runs.

Each DIR is a run folder or a committed agent folder (``train/agents/<name>``); its ``validation.json`` (written by
``train.callbacks.ValidationCallback``: one entry per validation, the deterministic policy on the same validation
seeds as the baselines) gives one panel: the agent's validation metric against training steps, and each
baseline's level on the same seeds as a dashed line. The metric is the one the run validated on (``mean_trace_p``,
``final_anmse`` or ``episode_return``, from the entries' keys). Styled by :mod:`baselines.style`.

    python -m train.curves train/agents/TargetTracking-v0_tracking_wall_ppo \\
        train/agents/CommAware-v0_paper_tracking_ppo --out train/ppo_scratch/scratch_curves.png
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["curves", "main", "plot"]

#: Metric key -> axis label.
LABELS = {"mean_trace_p": "tr P [m^2]", "final_anmse": "final ANMSE", "episode_return": "return"}


def curves(folder: Path) -> dict[str, Any]:
    """The learning curve of one run: ``{"name", "metric", "steps", "values", "baselines": {name: level}}``."""
    history = json.loads((Path(folder) / "validation.json").read_text())
    if not history:
        raise ValueError(f"{folder}: validation.json has no validation")
    metric = next((m for m in LABELS if m in history[0]), None)
    if metric is None:
        raise ValueError(f"{folder}: validation.json has none of the metrics {', '.join(LABELS)}")
    suffix = f"_{metric}"
    baselines = {k.removesuffix(suffix): float(v) for k, v in history[0].items() if k.endswith(suffix) and k != metric}
    return {
        "name": Path(folder).name,
        "metric": metric,
        "steps": [int(h["num_timesteps"]) for h in history],
        "values": [float(h[metric]) for h in history],
        "baselines": baselines,
    }


def plot(runs: Sequence[dict[str, Any]], path: Path) -> Path:
    """One panel per run (:func:`curves`), written as PNG to ``path``."""
    from baselines.results import write_figure
    from baselines.style import MARKERS, curve_style, figure

    fig = figure(3.6 * len(runs), 3.0)
    axes = fig.subplots(1, len(runs), squeeze=False)[0]
    for ax, run in zip(axes, runs, strict=True):
        steps = [s / 1000 for s in run["steps"]]
        ax.plot(steps, run["values"], marker=MARKERS[0], ms=4, label="PPO from scratch", **curve_style(0))
        for i, (name, level) in enumerate(run["baselines"].items(), 1):
            style = curve_style(i)
            ax.axhline(level, color=style["color"], ls="--", lw=1, label=name)
        ax.set_title(run["name"], fontsize=8)
        ax.set_xlabel("training steps [k]")
        ax.set_ylabel(f"validation {LABELS[run['metric']]}")
        if run["metric"] == "mean_trace_p":
            ax.set_yscale("log")
        ax.legend(fontsize=7)
    return write_figure(path, fig)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.curves", description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path, help="run or agent folders with a validation.json")
    parser.add_argument("--out", required=True, type=Path, help="the PNG to write")
    args = parser.parse_args(argv)
    try:
        runs = [curves(f) for f in args.folders]
    except (OSError, ValueError) as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    print(plot(runs, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
