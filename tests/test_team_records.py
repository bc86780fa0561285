"""The team's test-split result files (docs/team_results/*.json, train/agents/team/*/test.json) reproduce: their
command gives their episodes again, their summary is the statistics of their per-episode values, and an agent's
record names the committed model byte for byte (as tests/test_protocol.py checks the single-robot files)."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import shlex
from pathlib import Path

import numpy as np
import pytest

from baselines import team
from baselines.stats import mean_ci

ROOT = Path(__file__).resolve().parents[1]
TEAM_RECORDS = sorted((ROOT / "docs" / "team_results").glob("*.json")) + sorted(
    (ROOT / "train" / "agents" / "team").glob("*/test.json")
)


def test_every_team_agent_has_a_test_split_result():
    agents = sorted(p.parent for p in (ROOT / "train" / "agents" / "team").glob("*/model.zip"))
    assert agents and agents == sorted(p.parent for p in TEAM_RECORDS if p.name == "test.json")


@pytest.mark.parametrize("path", TEAM_RECORDS, ids=lambda p: p.stem if p.name != "test.json" else p.parent.name)
def test_team_record_summary_is_its_episodes_statistics(path):
    data = json.loads(path.read_text())
    assert data["split"] == "test" and data["command"].startswith("python -m baselines.team ")
    assert data["seeds"] == [1_000_000, 1_000_000 + data["episodes"] - 1]  # the first seeds of the test split
    for row in data["summary"]:
        per = data["per_episode"][f"{row['env']}|{row['scenario']}"][row["policy"]]
        assert per["seed"] == list(range(data["seeds"][0], data["seeds"][1] + 1))
        for key in ("mean_trace_p", "final_anmse", "episode_return", "delivery_ratio"):
            values = np.asarray(per[key])
            if np.all(np.isfinite(values)):
                assert row[key] == mean_ci(values).mean, (row["policy"], key)
    for spec in data["agents"].values():
        model = ROOT / spec["path"]
        assert hashlib.sha256(model.read_bytes()).hexdigest() == spec["sha256"], f"{model} is not the recorded model"


@pytest.mark.slow
@pytest.mark.parametrize("path", TEAM_RECORDS, ids=lambda p: p.stem if p.name != "test.json" else p.parent.name)
def test_team_record_reproduces(path, tmp_path):
    """The command of the file on its first two seeds gives its per-episode values: the planners bit for bit (their
    return to 1e-12, below), a torch agent to 1e-6 (across CPUs, as in tests/test_protocol.py)."""
    data = json.loads(path.read_text())
    argv = shlex.split(data["command"])[3:]
    keep, skip = [], {"--episodes", "--out", "--record", "--reach"}
    it = iter(argv)
    for arg in it:
        if arg in skip:
            next(it)
        elif arg != "--no-plots":
            keep.append(arg)
    if data["agents"]:
        pytest.importorskip("stable_baselines3")
    out = tmp_path / "run"
    assert team.main([*keep, "--episodes", "2", "--out", str(out), "--no-plots", "--resamples", "50"]) == 0
    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * len({r["policy"] for r in rows})
    for row in rows:
        recorded = data["per_episode"][f"{row['env']}|{row['scenario']}"][row["policy"]]
        i = recorded["seed"].index(int(row["seed"]))
        rel = 1e-6 if row["policy"].startswith(("agent", "team_sb3:")) else 0.0
        for key in ("mean_trace_p", "final_anmse", "episode_return", "delivery_ratio"):
            # The return sums the robots' terms; a disconnected robot's connection probability comes from its backlog
            # block, equal to the private copy's that made the file to rounding (commaware_core::team's tests), so
            # the sum may differ in its last bits. The station's metrics and the planners' decisions are bit for bit.
            rel_key = max(rel, 1e-12) if key == "episode_return" else rel
            want = recorded[key][i]
            if isinstance(want, float) and math.isnan(want):
                assert math.isnan(float(row[key])), (row["policy"], row["seed"], key)
            else:
                assert math.isclose(float(row[key]), want, rel_tol=rel_key), (row["policy"], row["seed"], key)
