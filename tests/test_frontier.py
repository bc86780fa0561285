"""benchmarks.frontier: the checkpointed H x B study (a tiny grid): pilots, seeds on dev, pairing with the
reference, --resume, the table and the figure."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.policies import make_policy
from baselines.runner import make_env, run_episode
from baselines.seeds import DEV
from benchmarks import frontier

ARGS = ["--presets", "tracking_wall", "--horizons", "2", "--beams", "2", "--budget-s", "0.01"]
ARGS += ["--min-seeds", "2", "--max-seeds", "2"]


def test_the_study_runs_resumes_and_pairs_with_the_reference(tmp_path):
    out = tmp_path / "frontier"
    assert frontier.main([*ARGS, "--out", str(out)]) == 0
    point = json.loads(frontier.point_path(out, "tracking_wall", 2, 2).read_text())
    ref = json.loads(frontier.point_path(out, "tracking_wall", 12, 16).read_text())
    assert [e["seed"] for e in point["episodes"]] == list(DEV.seeds(2))
    assert [e["seed"] for e in ref["episodes"]] == list(DEV.seeds(2))
    # The metric is the runner's for that policy and seed (one decision timed per step).
    env = make_env("commaware/TargetTracking-v0", "tracking_wall")
    rec = run_episode(env, make_policy("nonmyopic:horizon=2,beam_width=2", env), DEV.start)
    assert point["episodes"][0]["metric"] == rec.mean_trace_p
    assert len(point["episodes"][0]["decision_ms"]) == rec.n_steps
    table = out.with_suffix(".md").read_text()
    assert "| 2 | 2 | 2 |" in table and "2 seeds" in table and "reference" in table
    diff = np.mean([a["metric"] - b["metric"] for a, b in zip(point["episodes"], ref["episodes"], strict=True)])
    assert f"{diff:+.4g}" in table
    assert (tmp_path / "figures" / "frontier_tracking_wall.png").stat().st_size > 0
    # The timing pass: one decision of each point per state of one episode, every 10th step.
    timing = json.loads((out / "timing_tracking_wall.json").read_text())
    assert set(timing) == {"H2_B2", "H12_B16"} and len(timing["H2_B2"]) == len(timing["H12_B16"]) == 20
    # A second run refuses to overwrite; --resume runs nothing new.
    with pytest.raises(SystemExit):
        frontier.main([*ARGS, "--out", str(out)])
    before = frontier.point_path(out, "tracking_wall", 2, 2).read_text()
    assert frontier.main([*ARGS, "--out", str(out), "--resume"]) == 0
    assert frontier.point_path(out, "tracking_wall", 2, 2).read_text() == before


def test_the_clairvoyant_rows_are_the_policys_episodes_paired_with_the_reference(tmp_path):
    out = tmp_path / "frontier"
    assert frontier.main([*ARGS, "--out", str(out), "--clairvoyant", "3x2", "--clairvoyant-seeds", "2"]) == 0
    point = json.loads(frontier.point_path(out, "tracking_wall", 3, 2, "clairvoyant").read_text())
    ref = json.loads(frontier.point_path(out, "tracking_wall", 12, 16).read_text())
    assert [e["seed"] for e in point["episodes"]] == list(DEV.seeds(2)) and point["policy"] == "clairvoyant"
    env = make_env("commaware/TargetTracking-v0", "tracking_wall")
    rec = run_episode(env, make_policy("clairvoyant:horizon=3,beam_width=2", env), DEV.start)
    assert point["episodes"][0]["metric"] == rec.mean_trace_p
    table = out.with_suffix(".md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| clairvoyant, H 3 | 2 | 2 |"))
    diff = np.mean([a["metric"] - b["metric"] for a, b in zip(point["episodes"], ref["episodes"], strict=True)])
    assert f"{diff:+.4g}" in row and "--clairvoyant 3x2 --clairvoyant-seeds 2 --clairvoyant-only" in table
    # --clairvoyant-only on the same checkpoints runs nothing new and rewrites the same table.
    assert (
        frontier.main(
            [*ARGS, "--out", str(out), "--clairvoyant", "3x2", "--clairvoyant-seeds", "2", "--clairvoyant-only"]
        )
        == 0
    )
    assert out.with_suffix(".md").read_text() == table
