"""train.sweep: training sweeps on a real local Ray instance (Ray Tune): the summary of a seeds x points sweep,
its trials equal to train.ppo + baselines.evaluate run alone, a SIGKILLed sweep resumed to the same totals, and
bad sweep sections named."""

from __future__ import annotations

import copy
import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("ray.tune")

from baselines.evaluate import ScenarioSpec, evaluate
from tests.test_envs import SMALL
from train.config import ConfigError, load_config, parse_config, with_overrides
from train.ppo import train
from train.sweep import main as sweep_main
from train.sweep import plan_sweep

ROOT = Path(__file__).resolve().parents[1]
TRACKING = "commaware/TargetTracking-v0"
#: The committed train.ppo configs (a train.exit config, with an ``exit`` section, is tests/test_exit.py's).
CONFIGS = sorted(p for p in (ROOT / "train" / "configs").glob("*.yaml") if "exit" not in yaml.safe_load(p.read_text()))


def tiny_sweep_config(**train: object) -> dict:
    """A plain-policy PPO config on the SMALL world (2 sub-envs, 16-step rollouts, 20-step episodes), searching
    two learning rates."""
    return {
        TRACKING: {
            "n_envs": 2,
            "n_timesteps": 256,
            "policy": "train.policies.MapPolicy",
            "policy_kwargs": "dict(net_arch=dict(pi=[8], vf=[8]), features_extractor_kwargs=dict(channels=(4,), "
            "features_dim=8))",
            "normalize": "dict(norm_obs=False, norm_reward=True)",
            "env_kwargs": {
                **{k: list(v) if isinstance(v, tuple) else v for k, v in SMALL.items()},
                "max_episode_steps": 20,
                "reward_mode": "neg_trace_p",
            },
            "n_steps": 16,
            "batch_size": 32,
            "n_epochs": 1,
        },
        "train": {"checkpoint_freq": 64, "eval_freq": 0, "progress_bar": False, **train},
        "sweep": {"learning_rate": {"choice": [1.0e-4, 1.0e-3]}},
    }


def write(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture
def local_ray():
    import ray

    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()


@pytest.mark.slow
def test_sweep_summarizes_every_trial_and_each_equals_train_ppo_alone(tmp_path, local_ray):
    data = tiny_sweep_config()
    cfg = write(tmp_path / "tiny.yaml", data)
    storage = tmp_path / "sweeps"
    args = ["--config", str(cfg), "--seeds", "2", "--search", "grid", "--eval-episodes", "2", "--storage", str(storage)]
    assert sweep_main(args) == 0
    folder = storage / "tiny"
    trials = read_csv(folder / "trials.csv")
    assert len(trials) == 4 and not any(t["error"] for t in trials)
    assert {(t["train.seed"], t["learning_rate"]) for t in trials} == {
        (s, lr) for s in ("0", "1000") for lr in ("0.0001", "0.001")
    }
    assert all(int(t["num_timesteps"]) == 256 and int(t["eval_episodes"]) == 2 for t in trials)
    summary = read_csv(folder / "summary.csv")
    assert [r["point"] for r in summary] == ["learning_rate=0.0001", "learning_rate=0.001"]
    for row in summary:
        members = [float(t["agent_trace_p"]) for t in trials if t["point"] == row["point"]]
        assert int(row["n_seeds"]) == 2 and float(row["agent_trace_p"]) == pytest.approx(sum(members) / 2)
        assert float(row["agent_trace_p_ci_low"]) <= float(row["agent_trace_p"]) <= float(row["agent_trace_p_ci_high"])
    assert "| learning_rate=0.001 | 2 |" in (folder / "summary.md").read_text()
    assert (folder / "sweep.png").stat().st_size > 0
    # Every trial folder holds its train.ppo run and the held-out evaluation (synced by Tune).
    for t in trials:
        assert (Path(t["path"]) / "run" / "model.zip").is_file()
        assert len(read_csv(Path(t["path"]) / "run" / "eval" / "episodes.csv")) == 4
    # Determinism: a trial is train.ppo with its overrides, then the paired evaluation; run alone, the same.
    trial = next(t for t in trials if t["train.seed"] == "1000" and t["learning_rate"] == "0.001")
    alone = with_overrides({k: v for k, v in data.items() if k != "sweep"}, {"train.seed": 1000, "learning_rate": 1e-3})
    own = load_config(write(tmp_path / "alone.yaml", alone))
    train(own, tmp_path / "alone", log=lambda s: None)
    result = evaluate(
        TRACKING,
        [ScenarioSpec("paper_tracking", own.overrides)],
        [{"name": "sb3", "path": str(tmp_path / "alone" / "model.zip"), "label": "agent"}, "greedy_tot"],
        episodes=2,
        seed0=10000,
        workers=1,
        progress=False,
    )
    rows = {r["policy"]: r for r in result.summary}
    assert float(trial["agent_trace_p"]) == rows["agent"]["mean_trace_p"]
    assert float(trial["greedy_tot_trace_p"]) == rows["greedy_tot"]["mean_trace_p"]
    assert float(trial["diff_trace_p"]) == rows["agent"]["diff_trace_p"]
    assert float(trial["diff_trace_p_ci_high"]) == rows["agent"]["diff_trace_p_ci_high"]


def _wait_gone(pgid: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_a_sweep_killed_mid_trial_resumes_to_the_same_totals(tmp_path):
    # SIGKILL the sweep's whole process group (driver, Ray's local instance, the trial workers) once a trial has
    # reported a checkpoint to Tune; --resume restores the experiment and every trial ends at the same total.
    total = 2048
    cfg = write(tmp_path / "tiny.yaml", tiny_sweep_config(checkpoint_freq=256))
    storage = tmp_path / "sweeps"
    cmd = [sys.executable, "-m", "train.sweep", "--config", str(cfg), "--seeds", "2", "--search", "none"]
    cmd += ["--timesteps", str(total), "--eval-episodes", "2", "--storage", str(storage)]
    # Tune snapshots its experiment state every >= 10 s ("auto"); every 1 s here, so the kill comes soon after a
    # snapshot that knows a checkpoint (the resume path is the same).
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "TUNE_GLOBAL_CHECKPOINT_S": "1"}
    log = open(tmp_path / "killed.log", "wb")
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    folder = storage / "tiny"
    deadline = time.monotonic() + 120
    try:
        # A trial's second checkpoint exists only once the driver has processed the first report; an experiment
        # snapshot written after it knows that first checkpoint.
        while time.monotonic() < deadline and proc.poll() is None:
            second = [p.stat().st_mtime for p in folder.glob("trial_*/checkpoint_000001")]
            states = [p.stat().st_mtime for p in folder.glob("experiment_state-*.json")]
            if second and states and max(states) > min(second):
                break
            time.sleep(0.05)
        assert proc.poll() is None, (
            f"the sweep ended before it could be killed: {(tmp_path / 'killed.log').read_text()}"
        )
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        assert _wait_gone(proc.pid, 60), "processes of the killed sweep survived"
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()
    assert not (folder / "trials.csv").exists()  # the sweep did not finish
    resume = [*cmd[:5], "--storage", str(storage), "--resume"]
    done = subprocess.run(resume, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    trials = read_csv(folder / "trials.csv")
    assert len(trials) == 2 and not any(t["error"] for t in trials)
    assert all(int(t["num_timesteps"]) == total and t["agent_trace_p"] for t in trials)
    summary = read_csv(folder / "summary.csv")
    assert len(summary) == 1 and int(summary[0]["n_seeds"]) == 2
    # At least one trial continued from its checkpoint (train.ppo counts the resumes), rather than restarting.
    resumes = [json.loads((Path(t["path"]) / "run" / "progress.json").read_text())["resumes"] for t in trials]
    assert max(resumes) >= 1
    with pytest.raises(ConfigError, match=r"--resume cannot change the trials: seeds \(3, was 2\)"):
        plan_sweep(cfg, seeds=3, storage=storage, resume=True)


def test_bad_sweep_sections_name_the_key(tmp_path):
    good = tiny_sweep_config()

    def bad(sweep: dict) -> dict:
        data = copy.deepcopy(good)
        data["sweep"] = sweep
        return data

    cases = {
        r"sweep\.n_epoch: unknown hyperparameter": {"n_epoch": {"choice": [1, 2]}},
        r"sweep\.train\.seed: unknown hyperparameter": {"train.seed": {"choice": [1, 2]}},
        r"sweep\.learning_rate: a search spec is one of": {"learning_rate": {"normal": [0.0, 1.0]}},
        r"sweep\.learning_rate: loguniform needs 0 < low": {"learning_rate": {"loguniform": [0.0, 1.0]}},
        r"sweep\.learning_rate: uniform takes \[low, high\]": {"learning_rate": {"uniform": [1.0, 0.5]}},
        r"sweep\.n_epochs: randint takes \[low, high\], two integers": {"n_epochs": {"randint": [1.5, 3]}},
        r"sweep\.batch_size: choice takes a non-empty list": {"batch_size": {"choice": []}},
        r"sweep\.train\.eval_episodes = 20000: train\.eval_seed0 .*validation .*dev split": {
            "train.eval_episodes": {"choice": [10, 20000]}
        },
        r"sweep\.num_samples must be a positive integer": {"num_samples": 0, "gamma": {"choice": [0.9]}},
        r"sweep names no hyperparameter": {"num_samples": 3},
    }
    for message, sweep in cases.items():
        with pytest.raises(ConfigError, match=message):
            parse_config(bad(sweep), "cfg.yaml")
    ranged = write(tmp_path / "ranged.yaml", bad({"learning_rate": {"loguniform": [1e-5, 1e-3]}}))
    with pytest.raises(ConfigError, match=r"sweep\.learning_rate: a loguniform range has no grid"):
        plan_sweep(ranged, search="grid", storage=tmp_path)
    plain = write(tmp_path / "plain.yaml", {k: v for k, v in good.items() if k != "sweep"})
    with pytest.raises(ConfigError, match=r"--search random needs a sweep section"):
        plan_sweep(plain, search="random", storage=tmp_path)
    with pytest.raises(ConfigError, match=r"--seeds 10: .*at most 9 seeds"):
        plan_sweep(ranged, seeds=10, storage=tmp_path)
    with pytest.raises(ConfigError, match=r"--samples 3: draws apply to --search random"):
        plan_sweep(ranged, search="none", samples=3, storage=tmp_path)
    with pytest.raises(ConfigError, match=r"--resume: no sweep to resume"):
        plan_sweep(ranged, resume=True, storage=tmp_path)
    # A random search draws from the ranges (seeded), each draw trained with every seed.
    from ray.tune.search.variant_generator import generate_variants

    sweep = plan_sweep(ranged, seeds=3, samples=4, storage=tmp_path)
    assert sweep.settings["search"] == "random" and sweep.settings["samples"] == 4
    assert sweep.space["train.seed"] == {"grid_search": [0, 1000, 2000]}
    rng = np.random.default_rng(sweep.settings["search_seed"])  # one generator over the samples, as Tune's
    draws = [
        (v["train.seed"], v["learning_rate"])
        for _ in range(4)
        for _, v in generate_variants(sweep.space, constant_grid_search=True, random_state=rng)
    ]
    rates = sorted({lr for _, lr in draws})
    assert len(draws) == 12 and len(rates) == 4 and all(1e-5 <= lr <= 1e-3 for lr in rates)
    assert all(sorted(s for s, lr in draws if lr == rate) == [0, 1000, 2000] for rate in rates)
    # The CLI prints the error and exits 2 without starting Ray.
    assert sweep_main(["--config", str(ranged), "--search", "grid", "--storage", str(tmp_path)]) == 2


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_committed_sweep_sections_plan(path, tmp_path):
    cfg = load_config(path)
    if cfg.sweep is not None:
        sweep = plan_sweep(path, storage=tmp_path)
        assert set(sweep.space) == {"train.seed"} | (set(cfg.sweep) - {"num_samples"})
