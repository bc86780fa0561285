"""train.export: the agent folder of a run (everything a loader needs), loaded by ``baselines.evaluate``'s ``agent``
and ``sb3:`` policies; every committed agent is such a folder; loading one without the ``train`` extra or a
checkout fails with one clear error; ``sb3:RUN_DIR`` and a run stopped before its end."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import baselines.policies
from baselines.backends import MissingExtraError
from baselines.evaluate import evaluate
from baselines.evaluate import main as evaluate_main
from baselines.policies import agent_name, committed_agent, parse_policy
from baselines.runner import Chunk, run_chunk
from tests.test_envs import SMALL
from tests.test_train import AGENTS, TRACKING, tiny_config, write
from train.config import ConfigError, load_config
from train.export import export
from train.export import main as export_main
from train.ppo import main as ppo_main

NAME = "TargetTracking-v0_paper_tracking"  # the tiny config's env on its default preset
OVERRIDES = {**SMALL, "max_episode_steps": 5}


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A finished tiny training run (128 steps, a checkpoint, validations)."""
    tmp = tmp_path_factory.mktemp("run")
    out = tmp / "run"
    assert ppo_main(["--config", str(write(tmp, tiny_config())), "--out", str(out)]) == 0
    return out


@pytest.mark.slow  # a tiny real training run (the module's fixture)
def test_export_writes_what_a_loader_needs_and_evaluate_loads_it(run, tmp_path, monkeypatch):
    agents = tmp_path / "agents"
    assert export_main([str(run), "--name", NAME, "--out", str(agents)]) == 0
    folder = agents / NAME
    names = ("model.zip", "vecnormalize.pkl", "agent.json", "config.yaml", "progress.json", "validation.json")
    assert sorted(p.name for p in folder.iterdir()) == sorted((*names, "train_summary.json"))
    assert not [p for p in agents.iterdir() if p.name.startswith(".")]  # no temporary folder left
    assert (folder / "model.zip").read_bytes() == (run / "model.zip").read_bytes()
    assert (folder / "config.yaml").read_bytes() == (run / "config.yaml").read_bytes()
    agent = json.loads((folder / "agent.json").read_text())
    assert agent["algo"] == "ppo" and agent["policy_module"] == "train.policies"
    assert (agent["env_id"], agent["preset"]) == (TRACKING, "paper_tracking")
    assert agent["overrides"]["reward_mode"] == "neg_trace_p" and agent["overrides"]["max_episode_steps"] == 20
    assert agent["residual"]["horizon"] == 2 and agent["wrapper"] == "train.wrappers.PlannerResidual"
    assert agent["normalize"] == {"norm_obs": False, "norm_reward": True}
    assert agent["num_timesteps"] == 128
    assert agent["train_command"].startswith("python -m train.ppo --config ")
    assert agent["export_command"] == f"python -m train.export {run} --name {NAME} --out {agents}"
    assert json.loads((folder / "validation.json").read_text()) == json.loads((run / "validation.json").read_text())
    assert json.loads((folder / "train_summary.json").read_text())["num_timesteps"] == 128
    # The `agent` policy of baselines.evaluate finds it and acts as the run's own model does.
    monkeypatch.setattr(baselines.policies, "AGENTS_DIR", agents)
    assert committed_agent(TRACKING, "paper_tracking").options == {"path": str(folder / "model.zip")}
    policies = ["agent", f"sb3:{run}"]
    got = evaluate(TRACKING, None, policies, 2, workers=1, overrides=OVERRIDES, progress=False, reference=None)
    agent_records = [r for r in got.records if r.policy == "agent"]
    run_records = [r for r in got.records if r.policy == f"sb3:{run}"]
    assert len(agent_records) == len(run_records) == 2
    for a, b in zip(agent_records, run_records, strict=True):
        np.testing.assert_array_equal(a.positions, b.positions)
        assert a.mean_trace_p == b.mean_trace_p
    # Exporting again replaces the folder (atomically), also from the agent folder itself; a file beside the same
    # model (its test-split result) stays, beside another model it goes.
    (folder / "test.json").write_text("{}")
    assert export_main([str(folder), "--out", str(agents)]) == 0
    assert (folder / "model.zip").read_bytes() == (run / "model.zip").read_bytes()
    assert json.loads((folder / "agent.json").read_text())["train_command"] == agent["train_command"]
    assert (folder / "test.json").read_text() == "{}"
    notes: list[str] = []
    export(run, out=agents, model="best", log=notes.append)
    best = (run / "best" / "model.zip").read_bytes()
    assert (folder / "model.zip").read_bytes() == best
    if best != (run / "model.zip").read_bytes():  # the validation-best model is another one (here: at 64 steps)
        assert not (folder / "test.json").exists() and "dropped test.json of the previous model" in notes[0]


@pytest.mark.slow  # a tiny real training run (the module's fixture)
def test_export_names_the_problem(run, tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"looks up 'TargetTracking-v0_paper_tracking'"):
        export(run, "TargetTracking-v0_tracking_wall", tmp_path)
    stopped = tmp_path / "stopped"
    shutil.copytree(run / "checkpoint", stopped / "checkpoint")
    shutil.copyfile(run / "config.yaml", stopped / "config.yaml")
    assert export_main([str(stopped), "--out", str(tmp_path / "agents")]) == 2
    err = capsys.readouterr().err
    assert "no final model" in err and "it has: --model checkpoint" in err
    # A stopped run (no summary.json) exports its checkpoint with the checkpoint's record.
    folder = export(stopped, out=tmp_path / "agents", model="checkpoint", log=lambda s: None)
    assert json.loads((folder / "train_summary.json").read_text())["stopped"] is True
    assert not (tmp_path / "agents" / "TargetTracking-v0_tracking_wall").exists()


@pytest.mark.parametrize("path", AGENTS, ids=[p.parent.name for p in AGENTS])
def test_every_committed_agent_was_exported(path):
    agent = json.loads((path.parent / "agent.json").read_text())
    cfg = load_config(path.parent / "config.yaml")
    assert (agent["env_id"], agent["preset"]) == (cfg.env_id, cfg.scenario)
    assert agent["algo"] == cfg.train["algo"] and agent["policy_module"] == "train.policies"
    assert agent["export_command"] == f"python -m train.export train/agents/{path.parent.name}"
    variant = agent.get("variant")  # PPO from scratch: <Env>_<preset>_ppo
    assert path.parent.name == agent_name(cfg.env_id, cfg.scenario, variant)
    assert committed_agent(cfg.env_id, cfg.scenario, variant=variant).options == {"path": str(path)}  # no algo


def test_loading_an_agent_without_the_train_extra_or_a_checkout_says_so(monkeypatch, capsys, tmp_path):
    path = next(p for p in AGENTS if p.parent.name.startswith("TargetTracking-v0_"))
    env_id, preset = TRACKING, path.parent.name.split("_", 1)[1]
    for missing in ("stable_baselines3", "train.policies"):
        with monkeypatch.context() as m:
            m.setitem(sys.modules, missing, None)  # import of it fails, as where it is not installed
            with pytest.raises(MissingExtraError) as e:
                committed_agent(env_id, preset)
            message = str(e.value)
            assert "needs the `train` extra and a checkout of commaware" in message
            assert "make setup-train" in message and f"cannot import {missing}" in message
            with pytest.raises(MissingExtraError, match="train` extra"):
                parse_policy(f"sb3:{path}")
            argv = ["--env", env_id, "--scenario", preset, "--policies", "agent", "--episodes", "1"]
            assert evaluate_main([*argv, "--out", str(tmp_path / "eval")]) == 2
            err = capsys.readouterr().err
            assert "needs the `train` extra and a checkout" in err and "Traceback" not in err
    with pytest.raises(FileNotFoundError, match="train/agents of a checkout"):
        committed_agent(env_id, preset, agents_dir="/no/such/checkout/train/agents")


@pytest.mark.slow  # a tiny real training run (the module's fixture)
def test_sb3_takes_a_run_folder_and_names_the_checkpoint_of_a_stopped_run(run, tmp_path, capsys):
    assert parse_policy(f"sb3:{run}").options["path"] == str(run / "model.zip")
    stopped = tmp_path / "stopped"
    shutil.copytree(run / "checkpoint", stopped / "checkpoint")
    with pytest.raises(FileNotFoundError) as e:
        parse_policy(f"sb3:{stopped / 'model.zip'}")
    assert f"its last checkpoint is {stopped / 'checkpoint' / 'model.zip'} (128 steps)" in str(e.value)
    assert "--resume" in str(e.value)
    spec = parse_policy(f"sb3:{stopped}")
    assert spec.options["path"] == str(stopped / "checkpoint" / "model.zip")
    assert "using its last checkpoint" in capsys.readouterr().err
    (record,) = run_chunk(Chunk(TRACKING, spec, (10000,), None, OVERRIDES))
    assert record.n_steps == 5


@pytest.mark.slow  # a tiny real training run (the module's fixture)
def test_a_variant_is_its_own_folder_and_policy(run, tmp_path, monkeypatch):
    """``--variant ppo`` writes ``<Env>_<preset>_ppo`` (another trainer's agent beside the preset's own), which
    ``agent:variant=ppo`` loads under its own label; re-exporting the folder keeps the variant."""
    agents = tmp_path / "agents"
    assert export_main([str(run), "--variant", "ppo", "--out", str(agents)]) == 0
    folder = agents / f"{NAME}_ppo"
    assert [p.name for p in agents.iterdir()] == [folder.name]
    assert json.loads((folder / "agent.json").read_text())["variant"] == "ppo"
    assert export_main([str(folder), "--out", str(agents)]) == 0  # the variant comes from the folder
    assert sorted(p.name for p in agents.iterdir()) == [folder.name]
    monkeypatch.setattr(baselines.policies, "AGENTS_DIR", agents)
    assert committed_agent(TRACKING, "paper_tracking", variant="ppo").options == {"path": str(folder / "model.zip")}
    with pytest.raises(FileNotFoundError, match=f"committed: {folder.name}"):
        committed_agent(TRACKING, "paper_tracking")  # the preset's own agent is another folder
    got = evaluate(
        TRACKING,
        None,
        ["agent:variant=ppo", f"sb3:{run}"],
        1,
        workers=1,
        overrides=OVERRIDES,
        progress=False,
        reference=None,
    )
    mine = {r.policy: r for r in got.records}
    assert mine["agent:variant=ppo"].mean_trace_p == mine[f"sb3:{run}"].mean_trace_p
    for bad in ("PPO", "a-b", ""):
        with pytest.raises(ValueError, match="invalid variant"):
            parse_policy(f"agent:variant={bad}" if bad else {"name": "agent", "variant": 3})
    assert export_main([str(run), "--variant", "no way", "--out", str(agents)]) == 2
