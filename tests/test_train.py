"""train/: configs (RL-Zoo format, clear errors), the extractor and residual wrappers, a tiny PPO run and its
--resume, and every committed agent stepping through the evaluation harness."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from baselines.policies import make_policy
from baselines.residual import PLANNER_KEY, Residual
from baselines.runner import Chunk, make_env, run_chunk
from tests.test_envs import SMALL
from train.config import ConfigError, load_config, parse_config
from train.ppo import main as ppo_main

ROOT = Path(__file__).resolve().parents[1]
AGENTS = sorted(p for p in (ROOT / "train" / "agents").glob("*/model.zip"))
#: The committed train.ppo configs (a train.exit config, with an ``exit`` section, is tests/test_exit.py's).
CONFIGS = sorted(p for p in (ROOT / "train" / "configs").glob("*.yaml") if "exit" not in yaml.safe_load(p.read_text()))
TRACKING = "commaware/TargetTracking-v0"


def tiny_config(**train: object) -> dict:
    """A residual PPO config on the SMALL world: 2 sub-envs, 32-step rollouts, 20-step episodes."""
    return {
        TRACKING: {
            "n_envs": 2,
            "n_timesteps": 128,
            "policy": "train.policies.MapPolicy",
            "policy_kwargs": "dict(net_arch=dict(pi=[8], vf=[8]), zero_init_action=True, "
            "features_extractor_kwargs=dict(channels=(4,), features_dim=8))",
            "normalize": "dict(norm_obs=False, norm_reward=True)",
            "env_kwargs": {
                **{k: list(v) if isinstance(v, tuple) else v for k, v in SMALL.items()},
                "max_episode_steps": 20,
                "reward_mode": "neg_trace_p",
            },
            "env_wrapper": [{"train.wrappers.PlannerResidual": {"horizon": 2, "beam_width": 2, "scale": 0.5}}],
            "n_steps": 32,
            "batch_size": 32,
            "n_epochs": 1,
        },
        "train": {
            "checkpoint_freq": 64,
            "eval_freq": 64,
            "eval_episodes": 2,
            "eval_baselines": ["greedy_tgt", "nonmyopic:horizon=2,beam_width=2"],
            "progress_bar": False,
            **train,
        },
    }


def write(tmp_path: Path, data: dict, name: str = "cfg.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_committed_configs_parse(path):
    cfg = load_config(path)
    assert cfg.env_id in ("commaware/TargetTracking-v0", "commaware/CommAware-v0", "commaware/ChannelLearning-v0")


def test_bad_configs_name_the_problem(tmp_path):
    with pytest.raises(ConfigError, match=r"config file not found: .*missing\.yaml"):
        load_config(tmp_path / "missing.yaml")
    good = tiny_config()
    bad = {**good, TRACKING: {**good[TRACKING], "n_epoch": 3}}
    with pytest.raises(ConfigError, match=r"unknown hyperparameter commaware/TargetTracking-v0\.n_epoch"):
        parse_config(bad)
    with pytest.raises(ConfigError, match=r"unknown key\(s\) train\.torch_thread"):
        parse_config({**good, "train": {"torch_thread": 1}})
    with pytest.raises(ConfigError, match=r"unknown top-level key.*trian"):
        parse_config({**good, "trian": {}})
    with pytest.raises(ConfigError, match=r"env_kwargs.*not_a_key"):
        parse_config({TRACKING: {**good[TRACKING], "env_kwargs": {"not_a_key": 1}}})
    with pytest.raises(ConfigError, match=r"frame_stack.*not supported"):
        parse_config({TRACKING: {**good[TRACKING], "frame_stack": 4}})
    with pytest.raises(ConfigError, match=r"train\.seed .*outside the train .*validation split"):
        parse_config({**good, "train": {"seed": 9999}})
    # Validation on dev or test seeds is refused, naming the key and the split the seeds belong to.
    with pytest.raises(ConfigError, match=r"train\.eval_seed0 .*seed 1000000 .*in the test split"):
        parse_config({**good, "train": {"eval_seed0": 1_000_000, "eval_episodes": 5}})
    with pytest.raises(ConfigError, match=r"train\.eval_seed0 .*seed 10000 .*in the dev split"):
        parse_config({**good, "train": {"eval_seed0": 9990, "eval_episodes": 20}})
    # The CLI prints the error and exits 2.
    assert ppo_main(["--config", str(tmp_path / "missing.yaml")]) == 2
    assert ppo_main(["--config", str(write(tmp_path, bad))]) == 2
    # --resume without a checkpoint names the folder.
    assert ppo_main(["--config", str(write(tmp_path, good)), "--resume", "--out", str(tmp_path / "none")]) == 2


def test_map_cnn_takes_small_maps():
    import torch

    from train.extractors import MapCNN

    env = gym.make(TRACKING)
    extractor = MapCNN(env.observation_space)
    obs = {k: torch.as_tensor(v[None]) for k, v in env.observation_space.sample().items()}
    vector = sum(int(np.prod(env.observation_space[k].shape)) for k in ("robot", "target", "time"))
    assert extractor(obs).shape == (1, 128 + vector) == (1, extractor.features_dim)


def test_residual_wrapper_with_zero_action_is_the_planner():
    from train.wrappers import PlannerResidual

    base = gym.make(TRACKING, max_episode_steps=6, **SMALL)
    env = PlannerResidual(gym.make(TRACKING, max_episode_steps=6, **SMALL), horizon=3, beam_width=4)
    assert PLANNER_KEY in env.observation_space.spaces
    obs, _ = env.reset(seed=1)
    base.reset(seed=1)
    for _ in range(6):
        planner = base.unwrapped.planner_action("tgt", None, 3, 4)
        np.testing.assert_array_equal(obs[PLANNER_KEY], planner)
        obs, _, _, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        _, _, _, _, base_info = base.step(planner)
        assert info["trace_p"] == base_info["trace_p"]
    assert truncated
    r = Residual(scale=0.5)
    np.testing.assert_allclose(r.combine(np.array([0.9, -0.2], np.float32), np.array([1.0, 3.0])), [1.0, 0.3])


def test_planner_twins_share_the_world():
    from commaware.sb3 import make_sb3_vec_env

    from train.wrappers import PlannedTwinVecEnv, PlannerResidualVecEnv

    kw = {"horizon": 2, "beam_width": 2}
    native = make_sb3_vec_env(TRACKING, 4, max_episode_steps=5, reward_mode="neg_trace_p", **SMALL)
    twin = PlannedTwinVecEnv(native, threads=2, **kw)
    twin.seed(3)
    venv = PlannerResidualVecEnv(twin, threads=2, indices=twin.indices, **kw)
    obs = venv.reset()
    assert venv.num_envs == 2 and obs["maps"].shape[0] == 2
    for t in range(7):
        # A zero residual is the planner: each env and its twin do the same thing in the same world.
        obs, rewards, dones, infos = venv.step(np.zeros((2, 2), dtype=np.float32))
        assert list(rewards) == [0.0, 0.0]
        assert all(info["twin_trace_p"] == info["trace_p"] for info in infos)
        assert list(dones) == [t % 5 == 4] * 2
    obs, rewards, _, infos = venv.step(np.ones((2, 2), dtype=np.float32))
    for reward, info in zip(rewards, infos, strict=True):
        assert reward == pytest.approx(info["twin_trace_p"] - info["trace_p"], rel=1e-6)
    venv.close()


# SB3's advisory on the float maps "seeming to be an image" (see tests/test_sb3.py) is not raised by PPO's
# construction; no warning filter is needed here.
@pytest.mark.slow
def test_tiny_training_run_and_resume(tmp_path):
    cfg = write(tmp_path, tiny_config())
    out = tmp_path / "run"
    assert ppo_main(["--config", str(cfg), "--out", str(out)]) == 0
    progress = json.loads((out / "checkpoint" / "progress.json").read_text())
    assert progress["num_timesteps"] == 128
    for name in ("model.zip", "vecnormalize.pkl", "agent.json", "summary.json", "throughput.json"):
        assert (out / name).is_file(), name
    assert list((out / "tb").iterdir())
    assert json.loads((out / "agent.json").read_text())["residual"]["horizon"] == 2
    history = json.loads((out / "validation.json").read_text())
    assert history[0]["num_timesteps"] == 0 and "diff_vs_best" in history[0]
    # Zero-initialised action head: the untrained agent is its planner (paired difference exactly 0).
    assert history[0]["mean_trace_p"] == history[0]["nonmyopic:horizon=2,beam_width=2_mean_trace_p"]
    assert history[0]["diff_vs_best"] == 0.0
    # Resume to 256 (not a multiple of the 64-step rollout would be rounded up; this one is exact).
    assert ppo_main(["--config", str(cfg), "--out", str(out), "--resume", "--total-timesteps", "256"]) == 0
    assert json.loads((out / "progress.json").read_text())["num_timesteps"] == 256
    assert json.loads((out / "checkpoint" / "progress.json").read_text())["resumes"] == 1
    # The validations of the first run are kept, those of the resumed one appended, each step once.
    resumed = json.loads((out / "validation.json").read_text())
    assert resumed[: len(history)] == history and len(resumed) > len(history)
    steps = [row["num_timesteps"] for row in resumed]
    assert steps == sorted(set(steps)) and steps[-1] > 128
    # The agent it wrote runs through the harness like any checkpoint.
    overrides = {**SMALL, "max_episode_steps": 5}
    (record,) = run_chunk(Chunk(TRACKING, f"sb3:{out / 'model.zip'}", (10000,), None, overrides))
    assert record.n_steps == 5 and np.isfinite(record.mean_trace_p)


@pytest.mark.parametrize("path", AGENTS, ids=[p.parent.name for p in AGENTS])
def test_committed_agent_steps_through_the_harness(path):
    cfg = load_config(path.parent / "config.yaml")
    overrides = {**cfg.overrides, "max_episode_steps": 4}
    env = make_env(cfg.env_id, cfg.scenario, overrides)
    policy = make_policy(f"sb3:{path}", env)
    model = policy.model
    keys = set(env.observation_space.spaces) | ({PLANNER_KEY} if policy.residual is not None else set())
    assert set(model.observation_space.spaces) == keys
    assert model.action_space == env.action_space
    obs, _ = env.reset(seed=10000)
    action, _ = policy.predict(obs)
    assert env.action_space.contains(np.asarray(action, dtype=np.float32))
    (record,) = run_chunk(Chunk(cfg.env_id, f"sb3:{path}", (10000,), cfg.scenario, overrides))
    metric = record.final_anmse if cfg.env_id.endswith("ChannelLearning-v0") else record.mean_trace_p
    assert record.n_steps == 4 and np.isfinite(metric)
    assert (path.parent / "vecnormalize.pkl").is_file() == ("normalize" in cfg.hyperparams)
    # What the `agent` policy looks up (`agent:variant=V`: the folder's suffix, recorded in agent.json).
    variant = json.loads((path.parent / "agent.json").read_text()).get("variant")
    suffix = "" if variant is None else f"_{variant}"
    assert path.parent.name == f"{cfg.env_id.split('/')[1]}_{cfg.scenario}{suffix}"


def test_some_agent_is_committed():
    assert AGENTS, "train/agents/ holds no agent"


@pytest.mark.slow
def test_a_run_killed_at_any_moment_resumes_to_the_same_total(tmp_path):
    # Nothing lost (issue 10): SIGKILL a real training process once it has written a checkpoint, then
    # --resume: the checkpoint is complete (written atomically), and the run ends at the requested total.
    import os
    import signal
    import subprocess
    import sys
    import time

    cfg = write(tmp_path, tiny_config(checkpoint_freq=64, eval_freq=10_000))
    out = tmp_path / "run"
    total = 1024
    cmd = [sys.executable, "-m", "train.ppo", "--config", str(cfg), "--out", str(out), "--total-timesteps", str(total)]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    progress = out / "checkpoint" / "progress.json"
    deadline = time.monotonic() + 300
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if progress.is_file() and json.loads(progress.read_text())["num_timesteps"] >= 128:
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    killed_at = json.loads(progress.read_text())["num_timesteps"]
    assert 0 < killed_at < total
    assert ppo_main(["--config", str(cfg), "--out", str(out), "--resume", "--total-timesteps", str(total)]) == 0
    assert json.loads((out / "progress.json").read_text())["num_timesteps"] == total
    assert json.loads((out / "checkpoint" / "progress.json").read_text())["resumes"] == 1


def test_agent_policy_is_the_committed_agent_of_each_preset():
    from baselines.evaluate import evaluate

    own = [p for p in AGENTS if "variant" not in json.loads((p.parent / "agent.json").read_text())]  # not `_ppo`
    presets = sorted({p.parent.name.split("_", 1)[1] for p in own if p.parent.name.startswith("TargetTracking")})[:2]
    overrides = {"max_episode_steps": 3}
    got = evaluate(TRACKING, presets, ["agent"], 1, workers=1, overrides=overrides, progress=False, reference=None)
    for preset, record in zip(presets, got.records, strict=True):
        assert (record.policy, record.scenario) == ("agent", preset)
        path = ROOT / "train" / "agents" / f"TargetTracking-v0_{preset}" / "model.zip"
        (direct,) = run_chunk(Chunk(TRACKING, f"sb3:{path}", (record.seed,), preset, overrides))
        np.testing.assert_array_equal(record.positions, direct.positions)
        assert record.mean_trace_p == direct.mean_trace_p


def test_agent_policy_without_a_committed_agent_names_what_is_committed():
    from baselines.evaluate import evaluate

    with pytest.raises(FileNotFoundError, match=r"no committed agent for .*TargetTracking-v0 on 'paper_learning'"):
        evaluate(TRACKING, ["paper_learning"], ["agent"], 1, workers=1, progress=False)
    env = make_env(TRACKING, overrides={"max_episode_steps": 2})
    with pytest.raises(ValueError, match="committed_agent"):
        make_policy("agent", env)


@pytest.mark.slow
def test_validation_metric_is_the_configs(tmp_path):
    data = tiny_config(eval_metric="episode_return", eval_freq=10_000, checkpoint_freq=64)
    data[TRACKING]["n_timesteps"] = 64
    out = tmp_path / "run"
    assert ppo_main(["--config", str(write(tmp_path, data)), "--out", str(out)]) == 0
    first = json.loads((out / "validation.json").read_text())[0]
    baseline = first["nonmyopic:horizon=2,beam_width=2_episode_return"]
    assert "mean_trace_p" not in first and first["episode_return"] == baseline
    # diff_vs_best is signed so that negative means better: for a return, best is the highest baseline.
    best = max(first["greedy_tgt_episode_return"], baseline)
    assert first["diff_vs_best"] == pytest.approx(best - first["episode_return"], abs=1e-12)
    data["train"]["eval_metric"] = "reward"
    with pytest.raises(ConfigError, match=r"train\.eval_metric must be"):
        parse_config(data, tmp_path / "bad.yaml")


def plain_config(**train: object) -> dict:
    """``tiny_config`` without the residual (a plain actor, as train.bc fits), its action head not zeroed."""
    data = tiny_config(**train)
    del data[TRACKING]["env_wrapper"]
    data[TRACKING]["policy_kwargs"] = (
        "dict(net_arch=dict(pi=[8], vf=[8]), features_extractor_kwargs=dict(channels=(4,), features_dim=8))"
    )
    return data


def test_new_train_keys_are_checked(tmp_path):
    good = tiny_config()
    with pytest.raises(ConfigError, match=r"train\.algo must be one of ppo, recurrentppo, got 'dqn'"):
        parse_config({**good, "train": {"algo": "dqn"}})
    with pytest.raises(ConfigError, match=r"train\.init_from must be a path"):
        parse_config({**good, "train": {"init_from": 3}})
    cfg = write(tmp_path, tiny_config(init_from=str(tmp_path / "none.zip")))
    assert ppo_main(["--config", str(cfg), "--out", str(tmp_path / "run")]) == 2  # names the missing file
    from train.ppo import make_model

    for data, algo in ((tiny_config(algo="recurrentppo"), "recurrentppo"), (recurrent_config(algo="ppo"), "ppo")):
        with pytest.raises(ConfigError, match=rf"train\.algo '{algo}' needs a (recurrent|feed-forward) policy"):
            make_model(parse_config(data), None)


@pytest.mark.slow
def test_behaviour_cloning_fits_the_expert_and_warm_starts_ppo(tmp_path):
    import torch

    from baselines.policies import SB3Policy
    from train.bc import _held_out, collect
    from train.bc import main as bc_main
    from train.ppo import build_env, make_model

    expert = "nonmyopic:horizon=2,beam_width=2"
    cfg_path = write(tmp_path, plain_config())
    out = tmp_path / "bc"
    # 5 epochs of 5 Adam steps: one epoch moves the tiny network too little for a clear assertion.
    args = ["--config", str(cfg_path), "--out", str(out), "--episodes", "4", "--epochs", "5", "--batch-size", "8"]
    assert bc_main([*args, "--expert", expert, "--val-every", "2", "--lr", "0.01", "--no-progress"]) == 0
    for name in ("model.zip", "vecnormalize.pkl", "agent.json", "bc.json", "config.yaml"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "bc.json").read_text())
    assert summary["samples"] == 80 and summary["heldout_samples"] == 40 and summary["episodes_recorded"] == 4
    # The recorded observations again (same seeds, the expert acts: the same steps) and the expert's labels;
    # the steps it was fitted on (every 2nd episode was held out).
    cfg = load_config(cfg_path)
    venv, *_ = build_env(cfg, int(cfg.train["seed"]))
    data = collect(venv, make_policy(expert, venv), 4, 0.99)
    fitted = ~_held_out(data, 2)
    obs, labels = {k: v[fitted] for k, v in data.obs.items()}, data.actions[fitted]
    assert fitted.sum() == 40
    untrained = make_model(cfg, venv)  # the network train.bc started from (same seed)
    venv.close()
    env = make_env(TRACKING, None, cfg.overrides)
    cloned = make_policy(f"sb3:{out / 'model.zip'}", env)
    assert isinstance(cloned, SB3Policy) and cloned.residual is None
    after = np.mean(np.sum((cloned.model.predict(obs, deterministic=True)[0] - labels) ** 2, axis=1))
    before = np.mean(np.sum((untrained.predict(obs, deterministic=True)[0] - labels) ** 2, axis=1))
    assert after < 0.9 * before, (after, before)
    # It runs through the harness like any checkpoint.
    (record,) = run_chunk(Chunk(TRACKING, f"sb3:{out / 'model.zip'}", (10000,), None, {**cfg.overrides}))
    assert record.n_steps == 20 and np.isfinite(record.mean_trace_p)
    # DAgger: a round in which the clone acts and the expert labels adds its episodes, then fits on all.
    dagger = tmp_path / "dagger"
    args = ["--config", str(cfg_path), "--out", str(dagger), "--episodes", "4", "--epochs", "1", "--expert", expert]
    assert bc_main([*args, "--dagger", "1", "--dagger-episodes", "2", "--no-progress"]) == 0
    summary = json.loads((dagger / "bc.json").read_text())
    assert summary["samples"] == 80 + 40 and summary["episodes_recorded"] == 6
    assert [r["round"] for r in summary["history"] if r["epoch"] == 1] == [0, 1]
    # A residual config is refused (the message names the key).
    assert bc_main(["--config", str(write(tmp_path, tiny_config(), "res.yaml")), "--out", str(tmp_path / "r")]) == 2
    # PPO from the BC weights: the new model starts from exactly those, then trains.
    ft_path = write(tmp_path, plain_config(init_from=str(out / "model.zip"), eval_freq=0), "ft.yaml")
    ft = load_config(ft_path)
    venv, *_ = build_env(ft, 0)
    warm = make_model(ft, venv)
    venv.close()
    for key, value in cloned.model.policy.state_dict().items():
        assert torch.equal(warm.policy.state_dict()[key], value), key
    assert not all(
        torch.equal(untrained.policy.state_dict()[k], v) for k, v in cloned.model.policy.state_dict().items()
    )
    run = tmp_path / "ft"
    assert ppo_main(["--config", str(ft_path), "--out", str(run)]) == 0
    assert json.loads((run / "progress.json").read_text())["num_timesteps"] == 128
    # The fine-tune's reward statistics continue those of the demonstrations.
    from stable_baselines3.common.vec_env import VecNormalize

    with (out / "vecnormalize.pkl").open("rb") as f:
        bc_stats = __import__("pickle").load(f)
    with (run / "vecnormalize.pkl").open("rb") as f:
        ft_stats = __import__("pickle").load(f)
    assert isinstance(ft_stats, VecNormalize) and ft_stats.ret_rms.count > bc_stats.ret_rms.count


def recurrent_config(**train: object) -> dict:
    """``tiny_config`` as a RecurrentPPO residual with planner twins (``MapLstmPolicy``)."""
    data = tiny_config(**{"algo": "recurrentppo", "planner_twin": True, **train})
    data[TRACKING]["policy"] = "train.policies.MapLstmPolicy"
    data[TRACKING]["policy_kwargs"] = (
        "dict(net_arch=dict(pi=[8], vf=[8]), zero_init_action=True, lstm_hidden_size=8, "
        "features_extractor_kwargs=dict(channels=(4,), features_dim=8))"
    )
    return data


@pytest.mark.slow
def test_recurrent_ppo_run_resume_and_harness(tmp_path):
    from sb3_contrib import RecurrentPPO

    from baselines.policies import SB3Policy

    cfg = write(tmp_path, recurrent_config())
    out = tmp_path / "run"
    assert ppo_main(["--config", str(cfg), "--out", str(out)]) == 0
    assert json.loads((out / "agent.json").read_text())["algo"] == "recurrentppo"
    history = json.loads((out / "validation.json").read_text())
    # Zero-initialised action head: the untrained LSTM agent is its planner.
    assert history[0]["diff_vs_best"] == 0.0
    assert ppo_main(["--config", str(cfg), "--out", str(out), "--resume", "--total-timesteps", "256"]) == 0
    assert json.loads((out / "progress.json").read_text())["num_timesteps"] == 256
    assert json.loads((out / "checkpoint" / "progress.json").read_text())["resumes"] == 1
    # sb3:<path> finds the algorithm in agent.json; the LSTM state goes through predict.
    overrides = {**SMALL, "max_episode_steps": 5}
    env = make_env(TRACKING, None, overrides)
    policy = make_policy(f"sb3:{out / 'model.zip'}", env)
    assert isinstance(policy, SB3Policy) and isinstance(policy.model, RecurrentPPO)
    obs, _ = env.reset(seed=10000)
    _, state = policy.predict(obs, state=None, episode_start=np.ones(1, dtype=bool))
    assert state is not None and len(state) == 2  # (h, c) of the actor's LSTM
    (record,) = run_chunk(Chunk(TRACKING, f"sb3:{out / 'model.zip'}", (10000,), None, overrides))
    (again,) = run_chunk(Chunk(TRACKING, f"sb3:recurrentppo:{out / 'model.zip'}", (10000,), None, overrides))
    assert record.n_steps == 5 and np.isfinite(record.mean_trace_p) and record.mean_trace_p == again.mean_trace_p
    # Named as a PPO checkpoint it is refused (SB3's PPO.load would load it and drop the LSTM state).
    with pytest.raises(ValueError, match=r"agent\.json names algo 'recurrentppo', the spec 'ppo'"):
        make_policy(f"sb3:ppo:{out / 'model.zip'}", env)


@pytest.mark.slow
def test_rl_zoo_trains_a_tiny_config(tmp_path):
    # RL Zoo reads our config format (it ignores the train section) and trains through its own CLI; its model
    # loads and steps through the harness.
    import os
    import subprocess
    import sys

    data = plain_config()
    data[TRACKING]["normalize"] = False
    cfg = write(tmp_path, data)
    logs = tmp_path / "logs"
    # A deprecation warning inside RL Zoo (or what it imports) is an error here: it would break this CLI once
    # the deprecated API goes; the warning filter is set on the subprocess only.
    cmd = [
        sys.executable,
        "-W",
        "error::DeprecationWarning",
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        TRACKING,
        "--gym-packages",
        "commaware",
    ]
    cmd += ["-conf", str(cfg), "-n", "256", "--eval-freq", "-1", "-f", str(logs), "--seed", "0", "--num-threads", "1"]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT / "envs"), str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    proc = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-4000:]
    (model,) = logs.glob("ppo/*_1/*.zip")
    (record,) = run_chunk(Chunk(TRACKING, f"sb3:{model}", (10000,), None, {**SMALL, "max_episode_steps": 5}))
    assert record.n_steps == 5 and np.isfinite(record.mean_trace_p)
