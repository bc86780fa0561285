"""Seedable bootstrap statistics over seeds: CIs of means, paired differences, IQM and P(improvement).

The mean and the paired difference are the paper's metric and are computed here (percentile bootstrap, indices
from ``numpy.random.default_rng(seed)``); the robust statistics come from rliable (Agarwal et al., "Deep RL at
the edge of the statistical precipice", NeurIPS 2021): the interquartile mean (:func:`iqm_ci`) and the
probability of improvement (:func:`improvement_probability`), each with rliable's stratified bootstrap CI. Every
function's interval depends only on its values and the seed (not on which other groups are in the table or their
order), so a table is reproducible.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "BOOTSTRAP_SEED",
    "N_RESAMPLES",
    "Estimate",
    "bootstrap_indices",
    "improvement_probability",
    "iqm_ci",
    "mean_ci",
    "paired_difference",
]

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
    lower_is_better: bool = True,
) -> tuple[Estimate, float]:
    """Mean of ``values - reference`` (aligned by seed) with its bootstrap CI over seeds, and the fraction of
    seeds on which ``values`` is strictly better than ``reference``: below it (``lower_is_better``, as for tr P
    and the ANMSE) or above it (a return)."""
    a, b = _paired(values, reference)
    diff = a - b
    better = diff < 0.0 if lower_is_better else diff > 0.0
    wins = float(np.mean(better)) if diff.size else float("nan")
    return mean_ci(diff, confidence, n_resamples, seed), wins


def _paired(values: Sequence[float] | np.ndarray, reference: Sequence[float] | np.ndarray) -> tuple[np.ndarray, ...]:
    a = np.asarray(values, dtype=np.float64)
    b = np.asarray(reference, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(f"paired values need the same seeds: got shapes {a.shape} and {b.shape}")
    return a, b


@contextlib.contextmanager
def _numpy_global_seed(seed: int) -> Iterator[None]:
    """numpy's global generator seeded with ``seed`` inside, restored after.

    rliable 1.2's stratified bootstraps draw their indices with ``np.random.choice`` (the global generator) and
    ignore their ``random_state`` argument, so this is what makes its intervals reproducible.
    """
    state = np.random.get_state()  # noqa: NPY002 (rliable uses the legacy global generator)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def _rliable(
    data: np.ndarray | tuple[np.ndarray, np.ndarray], fn: Any, confidence: float, n_resamples: int, seed: int
) -> Estimate:
    from rliable import library as rly

    with _numpy_global_seed(seed):
        point, interval = rly.get_interval_estimates(
            {"x": data}, fn, reps=n_resamples, confidence_interval_size=confidence
        )
    return Estimate(float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0]))


def iqm_ci(
    values: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Estimate:
    """Interquartile mean of ``values`` (the mean of the middle 50 %: ``rliable.metrics.aggregate_iqm``) with
    rliable's stratified percentile bootstrap CI over the values (one task, runs = seeds)."""
    from rliable import metrics

    x = np.asarray(values, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"values must be 1-D (one per seed), got shape {x.shape}")
    if x.size == 0:
        return Estimate(float("nan"), float("nan"), float("nan"))
    return _rliable(x[:, None], lambda s: np.array([metrics.aggregate_iqm(s)]), confidence, n_resamples, seed)


def improvement_probability(
    values: Sequence[float] | np.ndarray,
    reference: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    lower_is_better: bool = True,
) -> Estimate:
    """P(policy better than reference): the probability that an episode of ``values`` is better than an
    independent episode of ``reference`` (ties count one half; ``rliable.metrics.probability_of_improvement``,
    the Mann-Whitney U statistic over n x n pairs), with rliable's stratified independent bootstrap CI.
    ``lower_is_better`` (tr P, the ANMSE) negates both before rliable's "greater is better"."""
    from rliable import metrics

    a, b = _paired(values, reference)
    if a.size == 0:
        return Estimate(float("nan"), float("nan"), float("nan"))
    sign = -1.0 if lower_is_better else 1.0
    return _rliable(
        (sign * a[:, None], sign * b[:, None]),
        lambda x, y: np.array([metrics.probability_of_improvement(x, y)]),
        confidence,
        n_resamples,
        seed,
    )
