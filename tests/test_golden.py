"""Golden rollouts (tests/golden): the stored digests guard every number of the simulator.

An intended change of the numbers is re-blessed with ``python -m tests.golden --bless``.
"""

from __future__ import annotations

import pytest

from tests import golden

STORED = golden.load()
CASES = [(c, s) for c in golden.cases() for s in golden.SEEDS]


def test_the_stored_file_covers_every_case():
    assert STORED["steps"] == golden.STEPS
    assert set(STORED["rollouts"]) == {golden.name(c, s) for c, s in CASES}


@pytest.mark.parametrize(("case", "seed"), CASES, ids=[golden.name(c, s) for c, s in CASES])
def test_rollout_matches_its_golden_digest(case, seed):
    key = golden.name(case, seed)
    assert golden.digest(case, seed) == STORED["rollouts"][key], (
        f"{key} changed: if the change of the numbers is intended, re-bless with `python -m tests.golden --bless`"
    )
