"""baselines: policies (single and native vector env), the episode runner, paired seeds, worker-count
independence, the evaluation CLI end to end, bad configurations, statistics, atomic outputs, an SB3 checkpoint."""

from __future__ import annotations

import csv
import dataclasses
import subprocess
import sys
from pathlib import Path

import commaware
import gymnasium as gym
import numpy as np
import pytest

from baselines import evaluate as ev
from baselines.policies import (
    NONMYOPIC_DEFAULTS,
    POLICY_NAMES,
    PlannerPolicy,
    make_policy,
    parse_policy,
    split_policy_list,
)
from baselines.results import atomic_write
from baselines.runner import EVAL_SEED0, Chunk, EpisodeRecord, make_env, run_chunk
from baselines.stats import mean_ci, paired_difference
from tests.test_envs import SMALL

ROOT = Path(__file__).resolve().parents[1]
TRACKING = "commaware/TargetTracking-v0"
IDS = list(commaware.ENV_IDS)
STEPS = 5
#: SMALL with short episodes: every test episode is 5 steps in a 20 m x 20 m world.
FAST = {**SMALL, "max_episode_steps": STEPS}
#: Every planner and the random policy, as specs.
POLICIES = [
    "greedy_tgt",
    "greedy_chnl",
    "greedy_tot",
    "chnl_optimal",
    "unaware",
    "random",
    "nonmyopic",
    "nonmyopic:horizon=2,beam_width=2",
]
SEEDS = (EVAL_SEED0, EVAL_SEED0 + 1)


def assert_records_equal(a: list[EpisodeRecord], b: list[EpisodeRecord]) -> None:
    """Bit-for-bit equality of two lists of records (every scalar, trace and kept world)."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        for f in dataclasses.fields(EpisodeRecord):
            x, y = getattr(ra, f.name), getattr(rb, f.name)
            if f.name == "world":
                assert (x is None) == (y is None)
                if x is not None:
                    for g in dataclasses.fields(x):
                        np.testing.assert_array_equal(getattr(x, g.name), getattr(y, g.name), err_msg=g.name)
            elif isinstance(x, np.ndarray):
                assert x.dtype == y.dtype and x.shape == y.shape, f.name
                np.testing.assert_array_equal(x, y, err_msg=f.name)
            else:
                assert x == y, f.name


# --- policies --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("spec", POLICIES)
def test_every_policy_runs_two_short_episodes(spec):
    records = run_chunk(Chunk(TRACKING, spec, SEEDS, overrides=FAST))
    assert [r.seed for r in records] == list(SEEDS)
    for r in records:
        assert (r.env_id, r.scenario, r.policy, r.n_steps) == (TRACKING, "paper_tracking", spec, STEPS)
        for key in EpisodeRecord.TRACES:
            assert getattr(r, key).shape == (STEPS,), key
        assert r.received.dtype == bool
        assert r.positions.shape == r.target.shape == (STEPS + 1, 2)
        assert np.all((r.positions >= 0.0) & (r.positions <= 20.0))
        assert r.mean_trace_p == pytest.approx(np.mean(r.trace_p))
        assert r.delivery_ratio == pytest.approx(np.mean(r.received))
        assert r.information == pytest.approx(np.sum(r.realized_innovation))
        assert r.final_anmse == r.anmse[-1]
        assert r.episode_return == pytest.approx(np.sum(r.reward))
        assert np.all(np.isfinite(r.trace_p)) and np.all(r.trace_p > 0)


@pytest.mark.parametrize("env_id", IDS)
def test_policies_run_on_every_env(env_id):
    for spec in ("greedy_tot", "nonmyopic:horizon=2,beam_width=2", "random"):
        (r,) = run_chunk(Chunk(env_id, spec, SEEDS[:1], overrides=FAST))
        assert r.n_steps == STEPS
        assert len(r.target) == (0 if env_id == "commaware/ChannelLearning-v0" else STEPS + 1)


@pytest.mark.parametrize(
    ("env_id", "objective"),
    [(TRACKING, "tgt"), ("commaware/CommAware-v0", "tot"), ("commaware/ChannelLearning-v0", "chnl")],
)
def test_nonmyopic_defaults(env_id, objective):
    env = make_env(env_id, overrides=FAST)
    policy = make_policy("nonmyopic", env)
    assert isinstance(policy, PlannerPolicy)
    assert (policy.objective, policy.gamma, policy.options) == (objective, None, dict(NONMYOPIC_DEFAULTS))
    assert NONMYOPIC_DEFAULTS == {"horizon": 12, "beam_width": 16}
    custom = make_policy({"name": "nonmyopic", "horizon": 8, "beam_width": 4, "objective": "chnl"}, env)
    assert (custom.objective, custom.options) == ("chnl", {"horizon": 8, "beam_width": 4})
    assert custom.label == "nonmyopic:horizon=8,beam_width=4,objective=chnl"


def test_nonmyopic_with_horizon_one_is_the_greedy_planner():
    greedy = run_chunk(Chunk(TRACKING, "greedy_tgt", SEEDS, overrides=FAST))
    one = run_chunk(Chunk(TRACKING, "nonmyopic:horizon=1,beam_width=3", SEEDS, overrides=FAST))
    for g, o in zip(greedy, one, strict=True):
        np.testing.assert_array_equal(g.positions, o.positions)


@pytest.mark.parametrize("spec", POLICIES)
@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
def test_predict_on_a_native_vector_env_returns_a_batch_of_valid_actions(spec, action_type):
    n = 3
    venv = gym.make_vec(TRACKING, num_envs=n, vectorization_mode="vector_entry_point", action_type=action_type, **FAST)
    obs, _ = venv.reset(seed=SEEDS[0])
    policy = make_policy(spec, venv)
    policy.reset(SEEDS[0])
    for _ in range(3):
        actions, state = policy.predict(obs, episode_start=np.ones(n, dtype=bool))
        assert state is None
        assert len(actions) == n
        assert venv.action_space.contains(np.asarray(actions, dtype=venv.action_space.dtype))
        assert all(venv.single_action_space.contains(a) for a in actions)
        obs, *_ = venv.step(actions)
    # Sub-env i acts as the single env reset with seed + i.
    obs, _ = venv.reset(seed=SEEDS[0])
    policy.reset(SEEDS[0])
    batch, _ = policy.predict(obs)
    for i in range(n):
        env = gym.make(TRACKING, action_type=action_type, **FAST)
        single_obs, _ = env.reset(seed=SEEDS[0] + i)
        single = make_policy(spec, env)
        single.reset(SEEDS[0] + i)
        action, _ = single.predict(single_obs)
        assert env.action_space.contains(action)
        np.testing.assert_array_equal(np.asarray(action), np.asarray(batch[i]))


def test_planner_policies_bind_through_the_sb3_adapter():
    pytest.importorskip("stable_baselines3")
    from commaware.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env(TRACKING, 2, seed=SEEDS[0], **FAST)
    obs = venv.reset()
    actions, _ = make_policy("greedy_tot", venv).predict(obs)
    np.testing.assert_array_equal(actions, venv.venv.planner_actions("tot"))
    with pytest.raises(ValueError, match="invalid env"):
        make_policy("greedy_tot", gym.make_vec(TRACKING, num_envs=1, vectorization_mode="sync", **FAST))


def test_random_policy_is_seeded_by_the_episode_seed():
    env = make_env(TRACKING, overrides=FAST)
    policy = make_policy("random", env)

    def actions(seed):
        policy.reset(seed)
        return np.stack([policy.predict(None)[0] for _ in range(4)])

    np.testing.assert_array_equal(actions(7), actions(7))
    assert not np.array_equal(actions(7), actions(8))


def test_split_policy_list_keeps_options_together():
    assert split_policy_list("greedy_tot,nonmyopic:horizon=8,beam_width=4,random") == [
        "greedy_tot",
        "nonmyopic:horizon=8,beam_width=4",
        "random",
    ]
    spec = parse_policy("nonmyopic:horizon=8,beam_width=4")
    assert (spec.name, dict(spec.options)) == ("nonmyopic", {"horizon": 8, "beam_width": 4})
    assert dict(parse_policy("greedy_tot:gamma=0.5").options) == {"gamma": 0.5}


# --- the runner: paired seeds, order and worker independence ---------------------------------------------


def test_same_seed_gives_every_policy_the_same_world():
    a = run_chunk(Chunk(TRACKING, "greedy_tgt", SEEDS, overrides=FAST, world_seeds=frozenset(SEEDS)))
    b = run_chunk(Chunk(TRACKING, "random", SEEDS, overrides=FAST, world_seeds=frozenset(SEEDS)))
    for ra, rb in zip(a, b, strict=True):
        assert ra.world is not None and rb.world is not None
        np.testing.assert_array_equal(ra.world.truth_snr_db, rb.world.truth_snr_db)
        np.testing.assert_array_equal(ra.world.prior_measurements, rb.world.prior_measurements)
        np.testing.assert_array_equal(ra.positions[0], rb.positions[0])
        np.testing.assert_array_equal(ra.target, rb.target)  # the true target x(t), step by step
        assert not np.array_equal(ra.positions, rb.positions)  # the policies did act differently
    # Different seeds are different worlds.
    assert not np.array_equal(a[0].world.truth_snr_db, a[1].world.truth_snr_db)
    assert not np.array_equal(a[0].target, a[1].target)


def test_a_chunk_depends_only_on_its_seeds():
    seeds = (EVAL_SEED0 + 3, EVAL_SEED0 + 1, EVAL_SEED0 + 2)
    for spec in ("random", "greedy_tot"):
        together = run_chunk(Chunk(TRACKING, spec, seeds, overrides=FAST))
        apart = [r for s in reversed(seeds) for r in run_chunk(Chunk(TRACKING, spec, (s,), overrides=FAST))][::-1]
        assert_records_equal(together, apart)
        assert_records_equal(together, run_chunk(Chunk(TRACKING, spec, seeds, overrides=FAST)))


def test_records_do_not_depend_on_the_worker_count():
    kwargs = {"overrides": FAST, "progress": False}
    policies = ["greedy_tot", "random", "nonmyopic:horizon=2,beam_width=2"]
    one = ev.evaluate([TRACKING], None, policies, 3, workers=1, **kwargs)
    two = ev.evaluate([TRACKING], None, policies, 3, workers=2, chunk_size=1, **kwargs)
    assert [(r.policy, r.seed) for r in one.records] == [(p, EVAL_SEED0 + i) for p in policies for i in range(3)]
    assert_records_equal(one.records, two.records)
    assert one.summary == two.summary


# --- evaluation: CLI, outputs, bad configs ---------------------------------------------------------------


def _set_args(overrides):
    return [a for key, value in overrides.items() for a in ("--set", f"{key}={value}")]


def test_cli_end_to_end(tmp_path):
    out = tmp_path / "run"
    cmd = [
        sys.executable,
        "-m",
        "baselines.evaluate",
        "--env",
        f"{TRACKING},commaware/ChannelLearning-v0",
        "--policies",
        "greedy_tot,random,nonmyopic:horizon=2,beam_width=2",
        "--policies",
        "unaware",
        "--episodes",
        "2",
        "--workers",
        "2",
        "--resamples",
        "200",
        "--save-steps",
        "--out",
        str(out),
        *_set_args(FAST),
    ]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "paired against greedy_tot" in done.stdout and "d tr P vs ref" in done.stdout
    assert "ANMSE [1e" in done.stdout  # the channel-learning block's headline
    too_wide = [line for line in done.stdout.splitlines() if len(line) > 100]
    assert not too_wide, too_wide
    names = {p.name for p in out.iterdir()}
    assert {"episodes.csv", "summary.csv", "steps.csv", "config.json"} <= names
    assert {
        "anmse_TargetTracking-v0_paper_tracking.png",
        "trace_p_TargetTracking-v0_paper_tracking.png",
        "trajectories_TargetTracking-v0_paper_tracking.png",
        "anmse_ChannelLearning-v0_paper_learning.png",
        "trajectories_ChannelLearning-v0_paper_learning.png",
    } <= names
    assert not [n for n in names if n.endswith(".tmp")]
    for png in out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with (out / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 * 4 * 2  # envs x policies x seeds
    assert {r["seed"] for r in rows} == {str(EVAL_SEED0), str(EVAL_SEED0 + 1)}
    with (out / "summary.csv").open() as f:
        summary = list(csv.DictReader(f))
    assert len(summary) == 2 * 4
    ref = [r for r in summary if r["policy"] == "greedy_tot"]
    assert all(float(r["diff_trace_p"]) == 0.0 for r in ref)
    with (out / "steps.csv").open() as f:
        assert sum(1 for _ in f) == 1 + 2 * 4 * 2 * STEPS


def test_evaluate_writes_its_folder_and_table(tmp_path):
    result = ev.evaluate(
        TRACKING, "paper_tracking", "greedy_tot,unaware", 2, workers=1, overrides=FAST, out=tmp_path, progress=False
    )
    assert result.out == tmp_path
    assert (tmp_path / "trajectories_TargetTracking-v0_paper_tracking.png").is_file()
    table = result.table()
    assert "unaware" in table and "tr P [m^2]" in table
    assert [r["policy"] for r in result.summary] == ["greedy_tot", "unaware"]
    assert result.config["seed0"] == EVAL_SEED0 and result.config["episodes"] == 2


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"policies": ["greedy_tot", "nope"]}, ValueError, r"unknown policy 'nope'.*greedy_tot"),
        ({"policies": ["nonmyopic:depth=3"]}, ValueError, r"unknown option\(s\) depth of policy 'nonmyopic'"),
        ({"policies": ["nonmyopic:horizon=0"]}, ValueError, r"invalid horizon"),
        ({"scenarios": ["paper_nope"]}, ValueError, r"unknown scenario preset 'paper_nope'.*paper_tracking"),
        ({"envs": ["commaware/Nope-v0"]}, ValueError, r"unknown env id 'commaware/Nope-v0'"),
        ({"overrides": {"alphaa": 1.0}}, ValueError, r"alphaa"),
        ({"policies": ["sb3:/no/such/model.zip"]}, FileNotFoundError, r"/no/such/model\.zip"),
        ({"policies": ["greedy_tot", "greedy_tot"]}, ValueError, r"duplicate policies: greedy_tot"),
    ],
)
def test_bad_configs_name_the_culprit(kwargs, error, match):
    args = {"envs": [TRACKING], "policies": ["greedy_tot"], "episodes": 1, "workers": 1, "progress": False}
    with pytest.raises(error, match=match):
        ev.evaluate(**{**args, **kwargs})


def test_bad_policies_raise_in_make_policy_too():
    env = make_env(TRACKING, overrides=FAST)
    with pytest.raises(ValueError, match="unknown policy 'greedy'") as e:
        make_policy("greedy", env)
    assert all(name in str(e.value) for name in POLICY_NAMES)
    with pytest.raises(FileNotFoundError, match=r"missing\.zip"):
        make_policy("sb3:ppo:missing.zip", env)


def test_cli_bad_config_exits_2_with_a_message(capsys, tmp_path):
    assert ev.main(["--policies", "nope", "--episodes", "1", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "unknown policy 'nope'" in capsys.readouterr().err
    assert ev.main(["--scenario", "paper_nope", "--out", str(tmp_path / "x"), "--quiet"]) == 2
    assert "unknown scenario preset 'paper_nope'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


# --- statistics and outputs ------------------------------------------------------------------------------


def test_bootstrap_is_seeded_and_paired():
    rng = np.random.default_rng(0)
    x = rng.normal(size=30)
    a, b = mean_ci(x), mean_ci(x)
    assert a == b
    assert a.low < a.mean < a.high
    assert mean_ci(x, seed=1) != a
    assert mean_ci(np.full(5, 2.5)) == mean_ci([2.5] * 5)
    assert mean_ci(np.full(5, 2.5)).low == 2.5
    diff, wins = paired_difference(x - 1.0, x)
    assert (diff.mean, diff.low, diff.high) == pytest.approx((-1.0, -1.0, -1.0))
    assert wins == 1.0
    # A shared per-seed offset cancels in the paired difference (not in the unpaired CIs).
    base = rng.normal(scale=10.0, size=30)
    diff, _ = paired_difference(base + 0.1 + rng.normal(scale=0.01, size=30), base)
    assert 0.09 < diff.low < diff.high < 0.11
    bands = mean_ci(np.stack([x, 2 * x], axis=1))
    assert bands.mean.shape == bands.low.shape == (2,)


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.csv"
    atomic_write(target, lambda f: f.write(b"old\n"))

    def fail(f):
        f.write(b"half")
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        atomic_write(target, fail)
    assert target.read_bytes() == b"old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


# --- stable-baselines3 checkpoints -----------------------------------------------------------------------


@pytest.mark.slow
def test_sb3_checkpoint_with_vecnormalize(tmp_path):
    pytest.importorskip("stable_baselines3")
    from commaware.sb3 import make_sb3_vec_env
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(make_sb3_vec_env(TRACKING, 2, seed=0, **FAST), norm_reward=True)
    model = PPO("MultiInputPolicy", venv, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    path = tmp_path / "ppo_tracking.zip"
    model.save(path)
    venv.save(tmp_path / "vecnormalize.pkl")

    env = make_env(TRACKING, overrides=FAST)
    obs, _ = env.reset(seed=SEEDS[0])
    for spec in (f"sb3:{path}", f"sb3:ppo:{path}", f"sb3:{path.with_suffix('')}"):
        policy = make_policy(spec, env)
        assert policy.vecnormalize is not None
        assert not policy.vecnormalize.training and not policy.vecnormalize.norm_reward
        action, _ = policy.predict(obs)
        assert env.action_space.contains(action)
        expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        np.testing.assert_array_equal(action, expected)

    # The same checkpoint in the runner (twice: reproducible) and on a native vector env.
    a = run_chunk(Chunk(TRACKING, f"sb3:{path}", SEEDS, overrides=FAST))
    assert_records_equal(a, run_chunk(Chunk(TRACKING, f"sb3:{path}", SEEDS, overrides=FAST)))
    assert a[0].n_steps == STEPS
    vec = gym.make_vec(TRACKING, num_envs=3, vectorization_mode="vector_entry_point", **FAST)
    vobs, _ = vec.reset(seed=SEEDS[0])
    actions, _ = make_policy(f"sb3:{path}", vec).predict(vobs)
    assert actions.shape == (3, 2) and vec.action_space.contains(actions)

    # Without vecnormalize.pkl the raw observations go in; a model of another action space is refused.
    (tmp_path / "vecnormalize.pkl").unlink()
    assert make_policy(f"sb3:{path}", env).vecnormalize is None
    with pytest.raises(ValueError, match="action space"):
        make_policy(f"sb3:{path}", make_env(TRACKING, overrides={**FAST, "action_type": "discrete"}))


def test_an_evaluation_killed_while_writing_leaves_only_complete_files(tmp_path):
    # Nothing lost (issue 10): SIGKILL a real `python -m baselines.evaluate` as soon as its first output appears.
    # Every file under its final name is complete (CSV rows all have the header's width, PNGs end with IEND);
    # only hidden .tmp files may be partial.
    import json
    import os
    import signal
    import time

    out = tmp_path / "eval"
    sets = [a for k, v in {**SMALL, "max_episode_steps": 5}.items() for a in ("--set", f"{k}={v!r}")]
    cmd = [sys.executable, "-m", "baselines.evaluate", "--policies", "greedy_tgt,random", "--episodes", "3"]
    cmd += ["--workers", "1", "--quiet", "--save-steps", "--out", str(out), *sets]
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if out.is_dir() and any(not p.name.startswith(".") for p in out.iterdir()):
                break
            time.sleep(0.001)
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    files = [p for p in out.iterdir() if not p.name.startswith(".")]
    assert files, "the run was killed before writing anything"
    for p in files:
        if p.suffix == ".csv":
            rows = list(csv.reader(p.read_text().splitlines()))
            assert len(rows) > 1 and all(len(r) == len(rows[0]) for r in rows), p
        elif p.suffix == ".png":
            assert p.read_bytes().endswith(b"IEND\xaeB`\x82"), p
        elif p.suffix == ".json":
            json.loads(p.read_text())


def test_default_scenario_overrides_are_checked_against_the_envs_own_preset():
    # reward_mode neg_trace_p exists for tracking only: the env's default preset decides, not the first preset.
    got = ev.evaluate(
        [TRACKING],
        [ev.ScenarioSpec(None, {**FAST, "reward_mode": "neg_trace_p"})],
        ["greedy_tgt"],
        1,
        workers=1,
        progress=False,
        reference=None,
    )
    assert got.records[0].episode_return == pytest.approx(-got.records[0].trace_p.sum())


def test_paired_final_anmse_difference():
    got = ev.evaluate(
        ["commaware/ChannelLearning-v0"],
        None,
        ["greedy_chnl", "random"],
        3,
        workers=1,
        overrides=FAST,
        progress=False,
        reference="greedy_chnl",
    )
    by = {p: np.array([r.final_anmse for r in got.records if r.policy == p]) for p in ("greedy_chnl", "random")}
    row = next(r for r in got.summary if r["policy"] == "random")
    diff = by["random"] - by["greedy_chnl"]
    assert row["diff_final_anmse"] == pytest.approx(diff.mean(), rel=1e-12)
    assert row["diff_final_anmse_ci_low"] <= row["diff_final_anmse"] <= row["diff_final_anmse_ci_high"]
    assert row["win_fraction_final_anmse"] == pytest.approx(np.mean(diff < 0))
    ref = next(r for r in got.summary if r["policy"] == "greedy_chnl")
    assert ref["diff_final_anmse"] == 0.0
