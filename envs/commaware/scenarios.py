"""The paper's scenario presets, read from the Rust core (the numbers live once, in ``sim/presets.rs``).

Presets:

- ``paper_fig2``: Fig. 2. 10 m x 10 m workspace centred at the origin, q_b = (20, 20), alpha = 4 dB^2,
  beta = 10 m, theta = (-12.89, 3.0), no fading, 0.2 % of the grid sampled.
- ``paper_learning``: Figs. 3-6. [0, 50] x [0, 50] m at 0.5 m (100 x 100 truth cells), q_b = (30, 30),
  alpha = 4 dB^2, beta = 10 m, Rician K = 5, threshold -55 dB, 1 % known at t = 0, 200 steps.
- ``paper_tracking``: Figs. 7-9. As ``paper_learning`` with alpha = 2 dB^2 and the sensing model
  eta = 0.05, eps = 0.01, rho = 5, r_s = 5 m.

The values the paper leaves open (u_max, the target's A and Theta, start positions) and why they were
chosen are documented in the Rust file ``rust/core/src/sim/presets.rs``. Every key can be overridden
by keyword, e.g. ``gymnasium.make("commaware/TargetTracking-v0", alpha=3.0, u_max=2.0)``.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from commaware._core import Scenario

__all__ = ["KEYS", "PRESETS", "Scenario", "get"]

#: Every override key.
KEYS: tuple[str, ...] = tuple(Scenario.keys())

#: Preset name -> its fields (read-only; values exactly as the Rust core holds them).
PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType(
    {name: MappingProxyType(Scenario(name).to_dict()) for name in Scenario.presets()}
)


def get(name: str, **overrides: Any) -> dict[str, Any]:
    """Fields of preset ``name`` with ``overrides`` applied and validated.

    Raises:
        ValueError: unknown preset, unknown key, or a value out of range (the message names the key).
    """
    return Scenario(name, **overrides).to_dict()
