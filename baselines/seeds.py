"""The seed splits: every seed range of the project is named here, once.

A seed fixes a whole world (``env.reset(seed=s)``: the channel, the prior measurements, the start, the target's
path and the noise; see :mod:`baselines.runner`), so seeds are data with a purpose, split like data:

| split | seeds | what it is for |
|---|---|---|
| ``train`` | 0 - 8,999 | training worlds (a vector env's sub-env i starts at ``train.seed + i``) |
| ``validation`` | 9,000 - 9,999 | the paired validations during training (``train.ppo``'s checkpoint choice) |
| ``dev`` | 10,000 - 999,999 | every decision made while developing (trainers, presets, planners, sweeps), the
  paper's figures, ad-hoc runs (``--seed0``) |
| ``test`` | 1,000,000 - 1,009,999 | final rows only, once per agent (``baselines.evaluate --split test --record``) |

An evaluation of N episodes on a split takes the split's first N seeds. The splits cannot overlap (a test says
so), and no other module writes a seed range: it asks this one.

Why a frozen test split: a result chosen among attempts on the seeds it reports is selection on the test set,
and at the noise level of tr P (heavy-tailed: a few episodes of 3-5 m^2 decide a mean) that decides the sign of
a 10 % difference. Decisions look at ``dev``; ``test`` is read once, after them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

__all__ = [
    "DEV",
    "SPLITS",
    "TEST",
    "TRAIN",
    "VALIDATION",
    "Split",
    "check_seeds",
    "get_split",
    "seeds_from",
    "split_of",
]


@dataclass(frozen=True)
class Split:
    """A named half-open seed range ``[start, stop)``."""

    name: str
    start: int
    stop: int
    purpose: str

    def __len__(self) -> int:
        return self.stop - self.start

    def __contains__(self, seed: object) -> bool:
        return isinstance(seed, int) and self.start <= seed < self.stop

    def seeds(self, n: int | None = None, offset: int = 0) -> range:
        """Seeds ``offset .. offset + n - 1`` of the split (default: all of them from ``offset``).

        Raises:
            ValueError: ``n`` or ``offset`` is not a non-negative integer, or the seeds run past the split.
        """
        for key, value in (("n", n), ("offset", offset)):
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 0):
                raise ValueError(f"invalid {key}: a non-negative integer, got {value!r}")
        n = len(self) - offset if n is None else n
        if offset + n > len(self):
            raise ValueError(
                f"the {self.name} split has {len(self)} seeds ({self.start}..{self.stop - 1}); "
                f"asked for {n} from offset {offset}"
            )
        return range(self.start + offset, self.start + offset + n)

    def __str__(self) -> str:
        return f"{self.name} ({self.start}..{self.stop - 1})"


TRAIN = Split("train", 0, 9_000, "training worlds")
VALIDATION = Split("validation", 9_000, 10_000, "paired validation during training (checkpoint choice)")
DEV = Split("dev", 10_000, 1_000_000, "every decision made while developing; ad-hoc runs")
TEST = Split("test", 1_000_000, 1_010_000, "final rows only, once per agent")

#: The splits by name, in order.
SPLITS: dict[str, Split] = {s.name: s for s in (TRAIN, VALIDATION, DEV, TEST)}


def get_split(name: str) -> Split:
    """The split called ``name``; ``ValueError`` naming the valid ones otherwise."""
    try:
        return SPLITS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown seed split {name!r}; valid: {', '.join(SPLITS)}") from None


def split_of(seed: int) -> Split | None:
    """The split holding ``seed`` (``None`` outside every split: a negative seed or one past the test split)."""
    return next((s for s in SPLITS.values() if seed in s), None)


def check_seeds(key: str, seeds: Iterable[int], split: Split | str) -> None:
    """Raises ``ValueError`` naming ``key`` unless every seed of ``seeds`` lies in ``split``.

    ``key`` is what the user wrote (a config key or a CLI option), so the message points at it.
    """
    split = get_split(split) if isinstance(split, str) else split
    seeds = [int(s) for s in seeds]
    bad = [s for s in seeds if s not in split]
    if bad:
        where = split_of(bad[0])
        raise ValueError(
            f"{key}: seed {bad[0]} is outside the {split} split"
            + (f" (it is in the {where.name} split: {where.purpose})" if where else "")
            + f"; {len(bad)} of {len(seeds)} seeds are outside"
        )


def seeds_from(seed0: int, n: int) -> range:
    """``n`` consecutive seeds from ``seed0`` (an ad-hoc range; :func:`check_seeds` says which split it is in)."""
    return range(int(seed0), int(seed0) + int(n))
