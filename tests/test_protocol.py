"""The evaluation protocol: named seed splits that cannot overlap, rliable's statistics in the summary, and the
test-split result files of the committed agents reproduce."""

from __future__ import annotations

import csv
import itertools
import json
import math
import shlex
from pathlib import Path

import numpy as np
import pytest

import baselines.evaluate as ev
from baselines import seeds
from baselines.runner import EpisodeRecord
from baselines.stats import BOOTSTRAP_SEED, improvement_probability, iqm_ci, mean_ci, paired_difference

ROOT = Path(__file__).resolve().parents[1]
TRACKING = "commaware/TargetTracking-v0"
FAST = {"max_episode_steps": 4}


def test_splits_are_disjoint_ordered_and_large_enough():
    splits = list(seeds.SPLITS.values())
    assert [s.name for s in splits] == ["train", "validation", "dev", "test"]
    for a, b in itertools.pairwise(splits):
        assert a.stop <= b.start, (a, b)  # ordered, hence disjoint
    for a in splits:  # no seed is in two splits
        for seed in (a.start, a.stop - 1):
            assert [s.name for s in splits if seed in s] == [a.name]
    assert len(seeds.TEST) >= 1000 and len(seeds.VALIDATION) >= 100
    assert seeds.split_of(0) is seeds.TRAIN and seeds.split_of(9000) is seeds.VALIDATION
    assert seeds.split_of(10_000) is seeds.DEV and seeds.split_of(seeds.TEST.start) is seeds.TEST
    assert seeds.split_of(-1) is None and seeds.split_of(seeds.TEST.stop) is None
    assert list(seeds.TEST.seeds(3)) == [seeds.TEST.start + i for i in range(3)]
    with pytest.raises(ValueError, match="test split has 10000 seeds"):
        seeds.TEST.seeds(len(seeds.TEST) + 1)
    with pytest.raises(ValueError, match="unknown seed split 'tset'; valid: train, validation, dev, test"):
        seeds.get_split("tset")


def test_evaluation_seeds_come_from_the_splits():
    assert ev.evaluation_seeds(None, None, 3) == ("dev", [10_000, 10_001, 10_002])
    assert ev.evaluation_seeds("test", None, 2) == ("test", [seeds.TEST.start, seeds.TEST.start + 1])
    assert ev.evaluation_seeds(None, 20_000, 2) == (None, [20_000, 20_001])
    with pytest.raises(ValueError, match=r"seed0: seed 1000000 is outside the dev .* in the test split"):
        ev.evaluation_seeds(None, seeds.TEST.start, 2)
    with pytest.raises(ValueError, match=r"seed0: seed 9000 .* in the validation split"):
        ev.evaluation_seeds(None, 9000, 2)
    with pytest.raises(ValueError, match=r"seed0: seed 1000000 .* test split"):
        ev.evaluation_seeds(None, seeds.TEST.start - 1, 2)  # the range runs into the test split
    with pytest.raises(ValueError, match="not both"):
        ev.evaluation_seeds("dev", 10_000, 2)
    with pytest.raises(ev.ConfigError, match="unknown seed split"):
        ev.evaluate(TRACKING, None, ["random"], 1, split="holdout", overrides=FAST, progress=False)


def test_cli_split_test_takes_the_first_seeds_and_record_refuses_to_overwrite(tmp_path):
    record = tmp_path / "test.json"
    args = ["--policies", "random,greedy_tgt", "--reference", "greedy_tgt", "--episodes", "2", "--split", "test"]
    args += ["--set", "max_episode_steps=4", "--resamples", "50", "--no-plots", "--quiet", "--workers", "1"]
    assert ev.main([*args, "--out", str(tmp_path / "run"), "--record", str(record)]) == 0
    config = json.loads((tmp_path / "run" / "config.json").read_text())
    assert config["split"] == "test" and config["seed0"] == seeds.TEST.start
    data = json.loads(record.read_text())
    assert data["split"] == "test" and data["seeds"] == [seeds.TEST.start, seeds.TEST.start + 1]
    assert data["command"].startswith("python -m baselines.evaluate ") and "--split test" in data["command"]
    assert len(data["commit"]) in (0, 40)
    assert data["per_episode"][f"{TRACKING}|paper_tracking"]["random"]["seed"] == data["seeds"]
    # The test split is read once: a second run does not replace the file.
    before = record.read_bytes()
    assert ev.main([*args, "--out", str(tmp_path / "again"), "--record", str(record)]) == 2
    assert record.read_bytes() == before


def _record(policy: str, seed: int, trace_p: float) -> EpisodeRecord:
    empty = np.zeros(1)
    return EpisodeRecord(
        env_id=TRACKING,
        scenario="fixed",
        policy=policy,
        seed=seed,
        n_steps=1,
        mean_trace_p=trace_p,
        delivery_ratio=1.0,
        information=0.0,
        final_anmse=1e-4,
        episode_return=-trace_p,
        trace_p=np.array([trace_p]),
        received=np.ones(1, dtype=bool),
        expected_innovation=empty,
        realized_innovation=empty,
        anmse=empty,
        anmse_realized=empty,
        reward=empty,
        positions=np.zeros((2, 2)),
        target=np.zeros((2, 2)),
    )


def test_rliable_numbers_equal_summary_csv(tmp_path):
    """summary.csv's IQM and P(better) with their CIs are rliable's on the same arrays (an independent call)."""
    from rliable import library as rly
    from rliable import metrics

    agent = np.array([0.3, 0.5, 2.0, 0.4, 0.35, 4.5, 0.6, 0.2, 0.45, 0.5, 1.1, 0.3])
    reference = np.array([0.4, 0.45, 1.5, 0.5, 0.3, 3.0, 0.7, 0.3, 0.5, 0.55, 0.9, 0.6])
    records = [_record("agent", 100 + i, v) for i, v in enumerate(agent)]
    records += [_record("ref", 100 + i, v) for i, v in enumerate(reference)]
    summary = ev.summarize(records, "ref", n_resamples=500)
    ev.write_results(tmp_path, records, summary, {}, plots=False)
    with open(tmp_path / "summary.csv") as f:
        row = next(r for r in csv.DictReader(f) if r["policy"] == "agent")

    np.random.seed(BOOTSTRAP_SEED)  # noqa: NPY002 (rliable 1.2 resamples with numpy's global generator)
    point, ci = rly.get_interval_estimates(
        {"a": agent[:, None]}, lambda s: np.array([metrics.aggregate_iqm(s)]), reps=500
    )
    assert float(row["iqm_trace_p"]) == point["a"][0] == pytest.approx(np.mean(np.sort(agent)[3:9]))
    assert (float(row["iqm_trace_p_ci_low"]), float(row["iqm_trace_p_ci_high"])) == (ci["a"][0, 0], ci["a"][1, 0])
    np.random.seed(BOOTSTRAP_SEED)  # noqa: NPY002
    point, ci = rly.get_interval_estimates(
        {"p": (-agent[:, None], -reference[:, None])},
        lambda x, y: np.array([metrics.probability_of_improvement(x, y)]),
        reps=500,
    )
    # P(agent's tr P < reference's) over all 12 x 12 pairs, ties one half: the definition, counted by hand.
    by_hand = (np.sum(agent[:, None] < reference[None, :]) + 0.5 * np.sum(agent[:, None] == reference[None, :])) / 144
    assert float(row["p_better_trace_p"]) == point["p"][0] == pytest.approx(by_hand)
    assert (float(row["p_better_trace_p_ci_low"]), float(row["p_better_trace_p_ci_high"])) == (
        ci["p"][0, 0],
        ci["p"][1, 0],
    )
    # The mean stays the headline; the half-width is relative to the reference's mean.
    assert float(row["mean_trace_p"]) == pytest.approx(agent.mean())
    diff = float(row["diff_trace_p_ci_high"]) - float(row["diff_trace_p_ci_low"])
    assert float(row["diff_trace_p_rel_halfwidth"]) == pytest.approx(diff / 2 / reference.mean())
    # A reproducible table: the global generator is left as it was, and the same call gives the same numbers.
    state = np.random.get_state()[1].copy()  # noqa: NPY002
    again = ev.summarize(records, "ref", n_resamples=500)
    assert np.array_equal(np.random.get_state()[1], state)  # noqa: NPY002
    assert again[0]["p_better_trace_p_ci_low"] == summary[0]["p_better_trace_p_ci_low"]


RESULT_FILES = sorted((ROOT / "train" / "agents").glob("*/test.json"))


def test_every_committed_agent_has_a_test_split_result():
    # An SB3 agent (model.zip) or a leaf value of the beam search (value.json, train.exit).
    agents = sorted(
        p.parent for name in ("model.zip", "value.json") for p in (ROOT / "train" / "agents").glob(f"*/{name}")
    )
    assert agents and [p.parent for p in RESULT_FILES] == agents


@pytest.mark.slow
@pytest.mark.parametrize("path", RESULT_FILES, ids=lambda p: p.parent.name)
def test_test_split_result_file_reproduces(path, tmp_path):
    """Rerunning a result file's command gives its episodes bit for bit (the agent's to 1e-6 across machines; its
    first two seeds here, to stay cheap), and its summary is what the statistics give on its per-episode values."""
    pytest.importorskip("stable_baselines3")
    data = json.loads(path.read_text())
    assert data["split"] == "test" and data["episodes"] >= 200
    argv = shlex.split(data["command"])[3:]
    keep, skip = [], {"--episodes", "--out", "--record"}
    it = iter(argv)
    for arg in it:
        if arg in skip:
            next(it)
        elif arg not in ("--quiet", "--no-plots"):
            keep.append(arg)
    out = tmp_path / "run"
    assert ev.main([*keep, "--episodes", "2", "--out", str(out), "--no-plots", "--quiet", "--resamples", "50"]) == 0
    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        recorded = data["per_episode"][f"{row['env']}|{row['scenario']}"][row["policy"]]
        i = recorded["seed"].index(int(row["seed"]))
        # The planners are Rust: bit for bit on every machine. A torch agent is bit for bit on one machine (any
        # run, process or thread count), but torch's float32 CPU kernels differ between CPUs and builds (PyTorch's
        # reproducibility notes: not guaranteed across platforms), and a last-bit change of an action moves the
        # episode by ~1e-9 relative (measured: 2.702988583 recorded, 2.702988582 on another EPYC, seed 1000000).
        rel = 1e-6 if row["policy"].startswith("agent") else 0.0
        for key in ("mean_trace_p", "final_anmse", "episode_return", "delivery_ratio"):
            assert math.isclose(float(row[key]), recorded[key][i], rel_tol=rel), (row["policy"], row["seed"], key)
    # The summary from the recorded episodes (an independent recomputation with the same statistics).
    reference = data["reference"]
    for row in data["summary"]:
        per = data["per_episode"][f"{row['env']}|{row['scenario']}"]
        mine, ref = np.array(per[row["policy"]][row["headline"]]), np.array(per[reference][row["headline"]])
        assert row["n_episodes"] == len(mine) == data["episodes"]
        assert row[row["headline"]] == mean_ci(mine).mean
        diff, _ = paired_difference(mine, ref)
        assert (row[f"diff_{'trace_p' if row['headline'] == 'mean_trace_p' else 'final_anmse'}_ci_low"]) == diff.low
        name = "trace_p" if row["headline"] == "mean_trace_p" else "final_anmse"
        assert row[f"iqm_{name}"] == iqm_ci(mine, n_resamples=10).mean
        if row["policy"] != reference:
            est = improvement_probability(mine, ref, n_resamples=200)
            assert row[f"p_better_{name}"] == est.mean


def test_report_prints_the_result_files_numbers():
    """The README's and the docs' final tables come from the result files through baselines.report."""
    from baselines import report

    assert RESULT_FILES
    records = [json.loads(p.read_text()) for p in RESULT_FILES]
    for record in records:
        table = report.markdown(record)
        assert record["command"] in table
        for row in record["summary"]:
            assert f"| {row['policy']} | {report._ci(row, row['headline'])} |" in table
    tracking = [r for r in records if r["summary"][0]["headline"] == "mean_trace_p"]
    assert report.combined(tracking).count("(reference)") == len(tracking)
    assert report.agents(records).count("\n| `") == len(records)


def test_scratch_table_pairs_the_ppo_agent_with_both_files_baselines():
    """The PPO-from-scratch table: every baseline of the _ppo file and of its residual agent's file (nonmyopic), each
    with PPO - baseline recomputed here (numpy on the per-episode values), and a companion on other seeds refused."""
    from baselines import report

    paths = [p for p in RESULT_FILES if p.parent.name.endswith("_ppo")]
    assert paths
    records = [json.loads(p.read_text()) for p in paths]
    companions = {}
    for i, p in enumerate(paths):
        residual = p.parent.with_name(p.parent.name.removesuffix("_ppo")) / "test.json"
        if residual.is_file():
            companions[i] = json.loads(residual.read_text())
    table = report.scratch(records, companions)
    for i, record in enumerate(records):
        key, per = next(iter(record["per_episode"].items()))
        agent = next(p for p in per if p.startswith("agent"))
        headline = record["summary"][0]["headline"]
        pool = {**(companions[i]["per_episode"][key] if i in companions else {}), **per}
        for policy in report.SCRATCH_POLICIES:
            if policy not in pool:
                continue
            diff = float(np.mean(np.array(per[agent][headline]) - np.array(pool[policy][headline])))
            env, scenario = key.split("|")
            label = f"| {env.split('/')[-1]}, `{scenario}` | `{policy}` |"
            row = next(line for line in table.splitlines() if line.startswith(label))
            assert f"| {report._g(diff, signed=True)} [" in row, (policy, row)
        assert table.count(f"`{record['command']}`") == 1
    if companions:
        i, other = next(iter(companions.items()))
        shifted = json.loads(json.dumps(other))
        for values in next(iter(shifted["per_episode"].values())).values():
            values["seed"] = [s + 1 for s in values["seed"]]
        with pytest.raises(ValueError, match="not the seeds"):
            report.scratch([records[i]], {0: shifted})
