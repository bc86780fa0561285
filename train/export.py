"""``python -m train.export RUN_DIR [--name <Env>_<preset>] [--model final|best|checkpoint] [--out train/agents]
[--variant V]``.

Writes the agent folder of a ``train.ppo`` run, everything a loader needs and nothing it has to guess (RL Zoo
keeps its trained agents apart from the code the same way), atomically (a temporary folder, then a rename):

| file | what |
|---|---|
| ``model.zip`` | the SB3 model, byte for byte the run's (``--model``: ``final`` = ``RUN_DIR/model.zip``, ``best`` = |
|  | ``RUN_DIR/best/``, the validation-best, ``checkpoint`` = ``RUN_DIR/checkpoint/``, the last checkpoint) |
| ``vecnormalize.pkl`` | the VecNormalize statistics saved with that model, if the config normalises |
| ``agent.json`` | ``algo``, ``policy_module``, ``env_id``, ``preset``, ``overrides``, ``residual`` (the planner |
|  | under a residual agent, or null), ``wrapper``, ``normalize``, ``num_timesteps`` (the model's), |
|  | ``train_command``, ``export_command`` (its ``--model`` says which model of the run it is), ``variant`` |
| ``config.yaml`` | the config the run was trained with (the run's copy) |
| ``progress.json`` | the model's checkpoint record (steps, seed block) |
| ``validation.json`` | the run's paired validations (``[]`` if it had none) |
| ``train_summary.json`` | the run's ``summary.json`` (steps, wall time, time split, command); a run stopped before |
|  | its end has none, and gets the checkpoint's record with ``"stopped": true`` |

The folder's name is what the ``agent`` policy of ``baselines.evaluate`` looks up: ``<Env>_<preset>`` of the
config (``--name`` is checked against it). Before the folder replaces an existing one, the agent is loaded from
it and acts once on its preset (:class:`baselines.policies.SB3Policy`), so a folder that cannot be loaded is
never written. ``RUN_DIR`` may be an agent folder itself (its files have the same names): re-exporting keeps its
``model.zip`` byte for byte and completes its ``agent.json``. Other files of an existing agent folder (such as
``test.json``, the model's test-split result) are kept when the model is the same, and dropped with the previous
model otherwise.
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import sys
from pathlib import Path
from typing import Any

from baselines.policies import AGENTS_DIR, agent_name, check_variant, checkpoint_policy_module
from baselines.residual import AGENT_FILE
from baselines.results import atomic_write, replace_folder, write_json
from train.config import ConfigError, TrainConfig, load_config
from train.ppo import RESIDUAL_WRAPPER, normalize_kwargs, residual_kwargs

__all__ = ["MODELS", "agent_record", "export", "main"]

#: ``--model`` -> the folder of the run holding that model.
MODELS = {"final": ".", "best": "best", "checkpoint": "checkpoint"}


def _read_json(path: Path, default: Any = None) -> Any:
    return json.loads(path.read_text()) if path.is_file() else default


def _train_command(summary: dict[str, Any]) -> str | None:
    """The summary's command as ``python -m train.ppo ...`` (older runs recorded ``sys.argv[0]``, a path)."""
    command = summary.get("command")
    if not command:
        return None
    return re.sub(r"^\S*train/ppo\.py(?=\s|$)", "python -m train.ppo", str(command))


def agent_record(cfg: TrainConfig, source: Path, command: str | None) -> dict[str, Any]:
    """The ``agent.json`` of the model in ``source`` (a folder of the run) trained with ``cfg``."""
    saved = _read_json(source / AGENT_FILE, {})
    residual = saved.get("residual")
    configured = residual_kwargs(cfg)
    if residual is None and configured is not None:
        raise ConfigError(f"{source / AGENT_FILE}: the config trains a residual agent, the agent file names none")
    progress = _read_json(source / "progress.json", {})
    preset = cfg.scenario or _default_preset(cfg.env_id)
    return {
        "algo": saved.get("algo") or cfg.train["algo"],
        "policy_module": checkpoint_policy_module(source / "model.zip"),
        "env_id": cfg.env_id,
        "preset": preset,
        "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.overrides.items()},
        "residual": residual,
        "wrapper": RESIDUAL_WRAPPER if residual is not None else None,
        "normalize": normalize_kwargs(cfg),
        "num_timesteps": progress.get("num_timesteps"),
        "train_command": command,
        "export_command": None,
    }


def _default_preset(env_id: str) -> str:
    from baselines.runner import default_preset

    return default_preset(env_id)


def _check_loads(folder: Path, record: dict[str, Any]) -> None:
    """Loads the agent from ``folder`` and takes one action on a short episode of its preset (raises if it cannot)."""
    from baselines.policies import SB3Policy
    from baselines.runner import make_env

    overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in record["overrides"].items()}
    env = make_env(record["env_id"], record["preset"], {**overrides, "max_episode_steps": 2})
    try:
        policy = SB3Policy(folder / "model.zip", env)
        obs, _ = env.reset(seed=0)
        action, _ = policy.predict(obs)
        if not env.action_space.contains(action):
            raise ValueError(f"{folder}: the agent's action {action!r} is not in the env's action space")
    finally:
        env.close()


def export(
    run: str | Path,
    name: str | None = None,
    out: str | Path = AGENTS_DIR,
    model: str = "final",
    command: str | None = None,
    log=print,
    variant: str | None = None,
) -> Path:
    """Writes the agent folder ``out/<name>`` of ``run``'s ``model`` (see the module docs); returns its path.
    ``variant`` (default: that of ``run`` when it is an agent folder) names another trainer's agent of the preset,
    ``<Env>_<preset>_<variant>`` (the ``agent:variant=V`` policy).

    Raises:
        FileNotFoundError: no such run folder, model or config (the message says what the run has).
        ConfigError: a bad config, or ``name`` is not the ``<Env>_<preset>`` of the config.
    """
    run = Path(run)
    if model not in MODELS:
        raise ValueError(f"invalid model {model!r}; valid: {', '.join(MODELS)}")
    source = (run / MODELS[model]).resolve()
    if not (source / "model.zip").is_file():
        have = [m for m, sub in MODELS.items() if (run / sub / "model.zip").is_file()]
        hint = f"; it has: {', '.join(f'--model {m}' for m in have)}" if have else ""
        raise FileNotFoundError(f"{run}: no {model} model ({source / 'model.zip'} missing){hint}")
    cfg = load_config(run / "config.yaml")
    if variant is None:
        variant = _read_json(run / AGENT_FILE, {}).get("variant") if (run / AGENT_FILE).is_file() else None
    expected = agent_name(cfg.env_id, cfg.scenario or _default_preset(cfg.env_id), check_variant(variant))
    if name is not None and name != expected:
        raise ConfigError(
            f"--name {name!r}: the `agent` policy looks up {expected!r} for this config ({cfg.env_id} on "
            f"{cfg.scenario or _default_preset(cfg.env_id)!r}); leave --name out or give that"
        )
    progress = _read_json(source / "progress.json", {})
    summary_file = next((f for f in (run / "summary.json", run / "train_summary.json") if f.is_file()), None)
    summary = _read_json(summary_file) if summary_file is not None else None
    record = agent_record(cfg, source, _train_command(summary or {}))
    record["export_command"] = command
    record["variant"] = variant
    # Everything is read before the folder is written: RUN_DIR may be the agent folder itself. The run's own files
    # are copied byte for byte.
    files = {"model.zip": source / "model.zip", "config.yaml": run / "config.yaml"}
    optional = {
        "vecnormalize.pkl": source / "vecnormalize.pkl",
        "progress.json": source / "progress.json",
        "validation.json": run / "validation.json",
        "train_summary.json": summary_file,
    }
    files.update({name: path for name, path in optional.items() if path is not None and path.is_file()})
    if record["normalize"] is not None and "vecnormalize.pkl" not in files:
        raise FileNotFoundError(f"{source}: the config normalises, vecnormalize.pkl is missing")
    data = {name: path.read_bytes() for name, path in files.items()}
    written = {
        AGENT_FILE: record,
        "progress.json": progress,
        "validation.json": [],  # a run without validations
        # A run stopped before its end has no summary: the checkpoint's record.
        "train_summary.json": {
            "env_id": cfg.env_id,
            "scenario": cfg.scenario,
            "num_timesteps": progress.get("num_timesteps"),
            "total_timesteps": progress.get("total_timesteps"),
            "stopped": True,
        },
    }

    # Files beside an agent of the same model (e.g. test.json, its test-split result) stay; another model drops them.
    target = Path(out) / expected
    ours = set(data) | set(written)
    others = sorted(p for p in target.iterdir() if p.is_file() and p.name not in ours) if target.is_dir() else []
    same = others and (target / "model.zip").is_file() and (target / "model.zip").read_bytes() == data["model.zip"]
    kept = {p.name: p.read_bytes() for p in others} if same else {}
    if others:
        names = ", ".join(p.name for p in others)
        log(f"kept {names} (the same model)" if same else f"dropped {names} of the previous model of {target}")

    def fill(folder: Path) -> None:
        for filename, content in {**kept, **data}.items():
            atomic_write(folder / filename, lambda f, content=content: f.write(content))
        for filename, obj in written.items():
            if filename not in data:
                write_json(folder / filename, obj)
        _check_loads(folder, record)

    dest = replace_folder(target, fill)
    log(f"exported {source / 'model.zip'} ({record['num_timesteps']} steps) -> {dest}")
    return dest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m train.export",
        description=__doc__.split("\n\n")[0],
        epilog="The folder's files: see the module docs (python -c 'import train.export; help(train.export)').",
    )
    parser.add_argument("run", metavar="RUN_DIR", help="the train.ppo run folder (its --out), or an agent folder")
    parser.add_argument("--name", default=None, help="<Env>_<preset>, checked against the config (default: it)")
    parser.add_argument(
        "--model",
        choices=list(MODELS),
        default="final",
        help="final (RUN_DIR/model.zip, default), best (the validation-best, RUN_DIR/best) or checkpoint "
        "(the last checkpoint of a stopped run, RUN_DIR/checkpoint)",
    )
    parser.add_argument("--out", default=str(AGENTS_DIR), help="the agents folder (default: train/agents)")
    parser.add_argument(
        "--variant",
        default=None,
        help="another trainer's agent of the preset: <Env>_<preset>_<variant>, the agent:variant=V policy "
        "(e.g. ppo, PPO from scratch; default: none, or RUN_DIR's when it is an agent folder)",
    )
    args = parser.parse_args(argv)
    command = "python -m train.export " + shlex.join(sys.argv[1:] if argv is None else argv)
    try:
        export(
            args.run, args.name, args.out, args.model, command, log=lambda s: print(s, flush=True), variant=args.variant
        )
    except (ConfigError, FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
