"""Seedable bootstrap statistics over seeds: percentile CIs of means and of paired differences.

Every function draws its resampling indices from ``numpy.random.default_rng(seed)`` for the number of
values it is given, so a group's interval depends only on its values and the seed (not on which other
groups are in the table or their order), and a table is reproducible.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["BOOTSTRAP_SEED", "N_RESAMPLES", "Estimate", "bootstrap_indices", "mean_ci", "paired_difference"]

#: Default number of bootstrap resamples.
N_RESAMPLES = 2000
#: Default seed of the bootstrap's generator.
BOOTSTRAP_SEED = 0


@dataclass(frozen=True)
class Estimate:
    """A mean with its percentile bootstrap confidence interval."""

    mean: float
    low: float
    high: float

    def __str__(self) -> str:
        return f"{_fmt(self.mean)} [{_fmt(self.low)}, {_fmt(self.high)}]"


def _fmt(value: float) -> str:
    if not np.isfinite(value):
        return "nan"
    return f"{value:.4g}"


def bootstrap_indices(n: int, n_resamples: int = N_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> np.ndarray:
    """(n_resamples, n) indices into n values, drawn with replacement from ``default_rng(seed)``."""
    return np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))


def mean_ci(
    values: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """Mean of ``values`` along axis 0 and its percentile bootstrap CI (over the first axis: the seeds).

    ``values`` of shape (n,) gives scalars; (n, T) gives per-time arrays (bands over seeds).
    """
    x = np.asarray(values, dtype=np.float64)
    if x.shape[0] == 0:
        nan = np.full(x.shape[1:], np.nan) if x.ndim > 1 else np.nan
        return Estimate(nan, nan, nan)  # type: ignore[arg-type]
    means = x[bootstrap_indices(x.shape[0], n_resamples, seed)].mean(axis=1)
    alpha = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [alpha, 1.0 - alpha], axis=0)
    mean = x.mean(axis=0)
    if x.ndim == 1:
        return Estimate(float(mean), float(low), float(high))
    return Estimate(mean, low, high)  # type: ignore[arg-type]


def paired_difference(
    values: Sequence[float] | np.ndarray,
    reference: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[Estimate, float]:
    """Mean of ``values - reference`` (aligned by seed) with its bootstrap CI over seeds, and the fraction of
    seeds on which ``values`` is strictly below ``reference`` (for tr P: the policy beats the reference)."""
    a = np.asarray(values, dtype=np.float64)
    b = np.asarray(reference, dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f"paired values need the same seeds: got {a.shape} and {b.shape}")
    diff = a - b
    wins = float(np.mean(diff < 0.0)) if diff.size else float("nan")
    return mean_ci(diff, confidence, n_resamples, seed), wins
