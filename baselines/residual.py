"""Residual policies over a planner: the learned action is added to the planner's.

A residual agent (``train/``, ``env_wrapper: train.wrappers.PlannerResidual``) sees the planner's action of
the current state as an extra observation entry ``planner`` (2,) and outputs a correction ``r`` in [-1, 1]^2;
the env receives ``clip(planner + scale * r, -1, 1)``. The planner reads only the robot's belief (never the
truth), so the agent sees nothing the planner policies do not. With ``r = 0`` the agent *is* the planner.

The spec lives in ``agent.json`` beside the checkpoint (``{"residual": {...}, "algo": "ppo"}``);
:class:`baselines.policies.SB3Policy` reads it, so ``sb3:<path.zip>`` evaluates a residual agent (and a
``recurrentppo`` one) like any other checkpoint.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import commaware
import numpy as np

__all__ = ["AGENT_FILE", "PLANNER_KEY", "Residual", "read_agent_algo", "read_agent_file"]

#: File beside a checkpoint describing how to run it (``{"residual": {...}}``).
AGENT_FILE = "agent.json"
#: Observation key carrying the planner's action.
PLANNER_KEY = "planner"


@dataclass(frozen=True)
class Residual:
    """The planner under a residual agent and the scale of the correction."""

    objective: str = "tgt"
    gamma: float | None = None
    horizon: int = commaware.NONMYOPIC_HORIZON
    beam_width: int = commaware.NONMYOPIC_BEAM_WIDTH
    scale: float = 0.5

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> Residual:
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown residual key(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}")
        out = cls(**values)
        if not (isinstance(out.horizon, int) and out.horizon >= 1):
            raise ValueError(f"invalid residual horizon: a positive integer, got {out.horizon!r}")
        if not (isinstance(out.beam_width, int) and out.beam_width >= 1):
            raise ValueError(f"invalid residual beam_width: a positive integer, got {out.beam_width!r}")
        if not float(out.scale) > 0:
            raise ValueError(f"invalid residual scale: a positive number, got {out.scale!r}")
        return out

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def planner(self, native: Any, vector: bool) -> np.ndarray:
        """The planner's action(s) of ``native`` (a commaware env or native vector env), float32."""
        if vector:
            out = native.planner_actions(self.objective, self.gamma, self.horizon, self.beam_width)
        else:
            out = native.planner_action(self.objective, self.gamma, self.horizon, self.beam_width)
        return np.asarray(out, dtype=np.float32)

    def combine(self, planner: np.ndarray, residual: np.ndarray) -> np.ndarray:
        """The env's action: ``clip(planner + scale * clip(residual, -1, 1), -1, 1)``."""
        r = np.clip(np.asarray(residual, dtype=np.float32), -1.0, 1.0)
        return np.clip(planner + np.float32(self.scale) * r, -1.0, 1.0).astype(np.float32)


def _agent_data(checkpoint: str | Path) -> dict[str, Any]:
    path = Path(checkpoint).with_name(AGENT_FILE)
    return json.loads(path.read_text()) if path.is_file() else {}


def read_agent_algo(checkpoint: str | Path) -> str | None:
    """The algorithm (``ppo``, ``recurrentppo``, ...) in ``agent.json`` beside ``checkpoint``, or None."""
    algo = _agent_data(checkpoint).get("algo")
    return None if algo is None else str(algo)


def read_agent_file(checkpoint: str | Path) -> Residual | None:
    """The residual spec in ``agent.json`` beside ``checkpoint``, or None (no file, or no residual)."""
    spec = _agent_data(checkpoint).get("residual")
    return None if spec is None else Residual.from_dict(spec)
