"""``python -m train.ppo --config train/configs/<name>.yaml [--resume] [--total-timesteps N] [--out DIR]``.

SB3 PPO (or sb3-contrib's ``RecurrentPPO``: ``train.algo: recurrentppo`` with ``policy:
train.policies.MapLstmPolicy``) on the native vector env (``commaware.sb3``): the config's RL-Zoo hyperparameters (see
:mod:`train.config`), ``VecMonitor`` episode statistics, optional ``VecNormalize`` (saved beside the checkpoint
as ``vecnormalize.pkl``), the residual-over-a-planner wrapper when ``env_wrapper`` names
``train.wrappers.PlannerResidual``, TensorBoard logs (``DIR/tb``), checkpoints (``DIR/checkpoint``: model,
VecNormalize, ``agent.json``, ``progress.json``; each written atomically), a paired validation against the
baselines on training-range seeds (``DIR/validation.json``, ``eval/*`` in TensorBoard), a progress bar, and
the time split (``DIR/throughput.json``). The final agent is ``DIR/model.zip`` (+ ``vecnormalize.pkl``,
``agent.json``): evaluate it with ``python -m baselines.evaluate --policies sb3:DIR,...`` (the run folder: its
``model.zip``, or the last checkpoint of a run stopped before its end) and commit it with ``python -m
train.export DIR`` (:mod:`train.export`).

``--resume`` continues from ``DIR/checkpoint`` and ends at the same total number of steps as an uninterrupted
run (the total is rounded up to whole rollouts, n_steps x n_envs). Ctrl-C stops a run: the state at the start of
the rollout it interrupted is saved as the checkpoint (unless a PPO update was under way: then the last checkpoint
stands), and one line names the checkpoint and the ``--resume`` command (exit status 130). One run at a time
writes into ``DIR``: ``DIR/train.lock`` holds the owner's pid (a lock the kernel drops when its process dies, so
the lock of a killed run is taken over, with a note), and a second run into the same folder is refused.

``train.init_from: PATH/model.zip`` starts a new run from that model's policy weights (and ``vecnormalize.pkl``
beside it), e.g. a behaviour-cloned actor of ``train.bc``.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import importlib
import json
import os
import shlex
import shutil
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from train.config import PPO_KEYS, ConfigError, TrainConfig, load_config

__all__ = [
    "LOCK_FILE",
    "RunLocked",
    "TrainingInterrupted",
    "algo_class",
    "build_env",
    "main",
    "make_model",
    "normalize_kwargs",
    "ppo_kwargs",
    "residual_kwargs",
    "run_lock",
    "train",
]

RESIDUAL_WRAPPER = "train.wrappers.PlannerResidual"


def _linear(value: float):
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * value

    return schedule


def ppo_kwargs(cfg: TrainConfig) -> dict[str, Any]:
    """The PPO constructor's arguments of ``cfg`` (RL Zoo's ``lin_<x>`` schedules understood)."""
    import torch
    from torch import nn

    out: dict[str, Any] = {}
    for key in PPO_KEYS:
        if key in cfg.hyperparams:
            value = cfg.hyperparams[key]
            if isinstance(value, str) and value.startswith("lin_"):
                value = _linear(float(value[4:]))
            out[key] = value
    policy = cfg.hyperparams.get("policy", "MultiInputPolicy")
    if "." in policy:
        module, _, name = policy.rpartition(".")
        try:
            policy = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as e:
            raise ConfigError(f"{cfg.path}: {cfg.env_id}.policy {policy!r} cannot be imported: {e}") from e
    out["policy"] = policy
    kwargs = cfg.hyperparams.get("policy_kwargs")
    if isinstance(kwargs, str):
        try:
            kwargs = eval(kwargs, {"dict": dict, "nn": nn, "torch": torch})
        except Exception as e:
            raise ConfigError(f"{cfg.path}: {cfg.env_id}.policy_kwargs {kwargs!r}: {e}") from e
    if kwargs:
        out["policy_kwargs"] = dict(kwargs)
    return out


def normalize_kwargs(cfg: TrainConfig) -> dict[str, Any] | None:
    """The ``VecNormalize`` keyword arguments of the config's ``normalize``, or None (no normalisation)."""
    value = cfg.hyperparams.get("normalize", False)
    if isinstance(value, str):
        try:
            value = eval(value, {"dict": dict})
        except Exception as e:
            raise ConfigError(f"{cfg.path}: {cfg.env_id}.normalize {value!r}: {e}") from e
    if value is True:
        return {}
    if not value:
        return None
    if not isinstance(value, dict):
        raise ConfigError(f"{cfg.path}: {cfg.env_id}.normalize must be a bool or a dict string, got {value!r}")
    return dict(value)


def residual_kwargs(cfg: TrainConfig) -> dict[str, Any] | None:
    """The keyword arguments of the residual wrapper, or None; other wrappers raise ``ConfigError``."""
    wrappers = cfg.hyperparams.get("env_wrapper")
    if wrappers is None:
        return None
    out = None
    for item in wrappers if isinstance(wrappers, list) else [wrappers]:
        name, kwargs = next(iter(item.items())) if isinstance(item, dict) else (item, {})
        if name != RESIDUAL_WRAPPER:
            raise ConfigError(
                f"{cfg.path}: {cfg.env_id}.env_wrapper {name!r} is not supported by train.ppo (native vector env); "
                f"supported: {RESIDUAL_WRAPPER}"
            )
        out = dict(kwargs or {})
    return out


def build_env(cfg: TrainConfig, seed: int, normalize_path: Path | None = None):
    """(VecNormalize or VecMonitor env, TimedVecEnv, residual wrapper or None, Residual or None)."""
    from commaware.sb3 import make_sb3_vec_env
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from baselines.residual import Residual
    from train.callbacks import TimedVecEnv
    from train.wrappers import PlannedTwinVecEnv, PlannerResidualVecEnv

    env_kwargs = cfg.env_kwargs
    n_envs = int(cfg.hyperparams["n_envs"])
    twin = bool(cfg.train["planner_twin"])
    n_native = 2 * n_envs if twin else n_envs
    venv: Any = make_sb3_vec_env(cfg.env_id, n_native, seed=seed, num_threads=cfg.train["env_threads"], **env_kwargs)
    timed = TimedVecEnv(venv)
    venv = timed
    residual_wrapper = None
    residual = None
    rkw = residual_kwargs(cfg)
    if twin and rkw is None:
        raise ConfigError(f"{cfg.path}: train.planner_twin needs the {RESIDUAL_WRAPPER} env_wrapper (its planner)")
    if rkw is not None:
        try:
            residual = Residual.from_dict(rkw)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{cfg.path}: {cfg.env_id}.env_wrapper {RESIDUAL_WRAPPER}: {e}") from e
        threads = cfg.train["planner_threads"]
        indices = None
        if twin:
            venv = PlannedTwinVecEnv(venv, threads=threads, **residual.to_dict())
            venv.seed(seed)
            indices = venv.indices
        residual_wrapper = PlannerResidualVecEnv(venv, threads=threads, indices=indices, **residual.to_dict())
        residual_wrapper.twin = venv if twin else None
        venv = residual_wrapper
    venv = VecMonitor(venv)
    norm = normalize_kwargs(cfg)
    if norm is not None:
        if normalize_path is not None and normalize_path.is_file():
            venv = VecNormalize.load(str(normalize_path), venv)
            venv.training = True
        else:
            gamma = cfg.hyperparams.get("gamma", 0.99)
            venv = VecNormalize(venv, gamma=gamma, **norm)
    return venv, timed, residual_wrapper, residual


def eval_metric(cfg: TrainConfig) -> str:
    """The validation metric: ``train.eval_metric``, else the env's (final ANMSE for channel learning, tr P)."""
    if cfg.train["eval_metric"] is not None:
        return str(cfg.train["eval_metric"])
    return "final_anmse" if cfg.env_id == "commaware/ChannelLearning-v0" else "mean_trace_p"


def algo_class(cfg: TrainConfig) -> type:
    """``stable_baselines3.PPO`` or ``sb3_contrib.RecurrentPPO`` (``train.algo``)."""
    if cfg.train["algo"] == "recurrentppo":
        from sb3_contrib import RecurrentPPO

        return RecurrentPPO
    from stable_baselines3 import PPO

    return PPO


def init_path(cfg: TrainConfig) -> Path | None:
    """``train.init_from`` as a path (``ConfigError`` if it is not a file), or None."""
    value = cfg.train["init_from"]
    if value is None:
        return None
    path = Path(value)
    if not path.is_file():
        raise ConfigError(f"{cfg.path}: train.init_from {value!r} is not a file (a model.zip, e.g. of train.bc)")
    return path


def _check_policy(cfg: TrainConfig, cls: type, policy: Any) -> None:
    """A recurrent policy needs ``train.algo: recurrentppo`` and the other way round (``ConfigError``)."""
    from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

    resolved = cls.policy_aliases.get(policy, policy) if isinstance(policy, str) else policy  # type: ignore[attr-defined]
    if not isinstance(resolved, type):
        return  # an unknown alias: SB3 names it
    recurrent = issubclass(resolved, RecurrentActorCriticPolicy)
    if recurrent != (cfg.train["algo"] == "recurrentppo"):
        want = "a recurrent policy (train.policies.MapLstmPolicy)" if not recurrent else "a feed-forward policy"
        raise ConfigError(
            f"{cfg.path}: train.algo {cfg.train['algo']!r} needs {want}; {cfg.env_id}.policy is {resolved.__name__}"
        )


def make_model(cfg: TrainConfig, venv: Any, tensorboard_log: str | None = None, checkpoint: Path | None = None):
    """The config's model on ``venv``: loaded from ``checkpoint``, or new (from ``train.init_from``'s policy
    weights when set; a network that does not match the config's is a ``ConfigError``)."""
    cls = algo_class(cfg)
    device = cfg.train["device"]
    if checkpoint is not None:
        return cls.load(str(checkpoint), env=venv, device=device, tensorboard_log=tensorboard_log)
    kwargs = ppo_kwargs(cfg)
    policy = kwargs.pop("policy")
    _check_policy(cfg, cls, policy)
    model = cls(policy, venv, tensorboard_log=tensorboard_log, seed=int(cfg.train["seed"]), device=device, **kwargs)
    init = init_path(cfg)
    if init is not None:
        from stable_baselines3.common.save_util import load_from_zip_file

        _, params, _ = load_from_zip_file(str(init), device=device)
        try:
            model.policy.load_state_dict(params["policy"])
        except (KeyError, RuntimeError) as e:
            raise ConfigError(f"{cfg.path}: train.init_from {str(init)!r} does not fit the config's policy: {e}") from e
    return model


def _rollout(cfg: TrainConfig) -> int:
    return int(cfg.hyperparams.get("n_steps", 2048)) * int(cfg.hyperparams["n_envs"])


#: The lock file of a run folder (see :func:`run_lock`).
LOCK_FILE = "train.lock"


class RunLocked(RuntimeError):
    """Another live process is training into the same folder (the message names it)."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped :func:`train`; ``checkpoint`` is the folder to ``--resume`` from (None: none yet) and
    ``num_timesteps`` its steps."""

    def __init__(self, checkpoint: Path | None, num_timesteps: int):
        super().__init__(checkpoint, num_timesteps)
        self.checkpoint = checkpoint
        self.num_timesteps = num_timesteps


@contextlib.contextmanager
def run_lock(out: Path, log: Callable[[str], None] = print) -> Iterator[Path]:
    """Holds ``out/train.lock`` while a run writes into ``out``: an ``flock`` (the kernel releases it when the
    process ends, however it ends) on a file holding the owner's pid, host and start time.

    A lock file whose lock is free but which still names a process is the lock of a run that died without
    cleaning up: it is taken over, with a note through ``log``. The file is emptied at the end.

    Raises:
        RunLocked: another live process holds the lock (the message names its pid and how to proceed).
    """
    import fcntl

    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_FILE
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)  # not inherited by subprocesses (O_CLOEXEC)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _lock_owner(path)
            raise RunLocked(
                f"{out} is in use by another training run ({owner}): two runs in one folder would overwrite each "
                f"other's checkpoints; wait for it to end, stop it, or give another --out"
            ) from None
        previous = os.read(fd, 4096).decode(errors="replace").strip()
        if previous:
            log(f"note: took over the stale lock {path} of {_describe(previous)}, which is no longer running")
        owner = {"pid": os.getpid(), "host": socket.gethostname(), "started": _now()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(owner) + "\n").encode(), 0)
        try:
            yield path
        finally:
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the lock


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def _describe(text: str) -> str:
    try:
        owner = json.loads(text)
        return f"pid {owner['pid']} on {owner['host']}, started {owner['started']}"
    except (ValueError, KeyError, TypeError):
        return f"an unknown owner ({text[:80]!r})"


def _lock_owner(path: Path) -> str:
    try:
        return _describe(path.read_text().strip())
    except OSError:
        return "an unknown owner"


@contextlib.contextmanager
def _no_sigint() -> Iterator[None]:
    """A second Ctrl-C does not interrupt the save of the interrupted run (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def train(
    cfg: TrainConfig,
    out: Path,
    resume: bool = False,
    total_timesteps: int | None = None,
    log=print,
    on_checkpoint: Callable[[Path, dict[str, Any]], None] | None = None,
    command: str | None = None,
) -> dict[str, Any]:
    """Trains (or resumes) the config's agent into ``out``; returns the run's summary (also ``summary.json``).

    ``on_checkpoint(folder, progress)`` runs after each checkpoint is complete (the last one at the total);
    ``command`` is the command line recorded in the summary (default: ``sys.argv``).

    Raises:
        RunLocked: another run is writing into ``out`` (:func:`run_lock`).
        TrainingInterrupted: Ctrl-C (a ``KeyboardInterrupt``), after the checkpoint is saved.
    """
    if resume and not (out / "checkpoint" / "progress.json").is_file():
        raise FileNotFoundError(f"--resume: no checkpoint in {out / 'checkpoint'} (progress.json missing)")
    with run_lock(out, log):
        return _train(cfg, out, resume, total_timesteps, log, on_checkpoint, command)


def _train(
    cfg: TrainConfig,
    out: Path,
    resume: bool,
    total_timesteps: int | None,
    log: Callable[[str], None],
    on_checkpoint: Callable[[Path, dict[str, Any]], None] | None,
    command: str | None,
) -> dict[str, Any]:
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from baselines.results import write_text
    from baselines.seeds import TRAIN, VALIDATION
    from train.callbacks import (
        CheckpointCallback,
        EpisodeStatsCallback,
        ProgressBarCallback,
        TimingCallback,
        ValidationCallback,
        save_agent,
    )

    torch.set_num_threads(int(cfg.train["torch_threads"]))
    rollout = _rollout(cfg)
    requested = int(total_timesteps if total_timesteps is not None else cfg.hyperparams["n_timesteps"])
    total = -(-requested // rollout) * rollout
    ckpt = out / "checkpoint"
    progress: dict[str, Any] = {}
    if resume:
        progress = json.loads((ckpt / "progress.json").read_text())
    shutil.copyfile(cfg.path, out / "config.yaml") if cfg.path.is_file() and not resume else None
    n_envs = int(cfg.hyperparams["n_envs"])
    resumes = int(progress.get("resumes", -1)) + 1 if resume else 0
    # A resumed run draws fresh training worlds (the next block of training seeds, inside the train split).
    seed = (int(cfg.train["seed"]) + n_envs * resumes) % (TRAIN.stop - n_envs)
    init = None if resume else init_path(cfg)
    stats = ckpt / "vecnormalize.pkl" if resume else (init.with_name("vecnormalize.pkl") if init else None)
    venv, timed, residual_wrapper, residual = build_env(cfg, seed, stats)
    vecnormalize = venv if isinstance(venv, VecNormalize) else None
    model = make_model(cfg, venv, str(out / "tb"), ckpt / "model.zip" if resume else None)
    if resume:
        log(f"resumed from {ckpt} at {model.num_timesteps} steps (seed block {resumes})")
    elif init is not None:
        log(f"policy weights from {init}" + (f" (and {stats})" if vecnormalize is not None and stats.is_file() else ""))
    timing = TimingCallback(timed, residual_wrapper)
    extra = lambda: {"total_timesteps": total, "resumes": resumes, "seed": seed}  # noqa: E731
    checkpoint = CheckpointCallback(
        ckpt, int(cfg.train["checkpoint_freq"]), vecnormalize, residual, timing, extra, on_checkpoint
    )
    callbacks: list[Any] = [timing, EpisodeStatsCallback(), checkpoint]
    validation = None
    if int(cfg.train["eval_freq"]) > 0 and int(cfg.train["eval_episodes"]) > 0:
        seed0 = int(cfg.train["eval_seed0"])
        validation = ValidationCallback(
            cfg.env_id,
            cfg.scenario,
            cfg.overrides,
            list(VALIDATION.seeds(int(cfg.train["eval_episodes"]), offset=seed0 - VALIDATION.start)),
            list(cfg.train["eval_baselines"]),
            int(cfg.train["eval_freq"]),
            out,
            vecnormalize,
            residual,
            timing,
            log,
            metric=eval_metric(cfg),
        )
        callbacks.append(validation)
    bar = ProgressBarCallback(total) if cfg.train["progress_bar"] else None
    if bar is not None:
        callbacks.append(bar)
    remaining = total - int(model.num_timesteps)
    log(f"training {cfg.env_id} ({cfg.scenario or 'default'}) to {total} steps ({remaining} to go) -> {out}")
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        if remaining > 0:
            model.learn(
                remaining,
                callback=CallbackList(callbacks),
                reset_num_timesteps=not resume,
                tb_log_name=cfg.train["algo"],
                progress_bar=False,
            )
    except KeyboardInterrupt:
        with _no_sigint():
            if bar is not None:
                bar.close()
            checkpoint.save_interrupted()
            venv.close()
        saved = json.loads((ckpt / "progress.json").read_text()) if (ckpt / "progress.json").is_file() else None
        raise TrainingInterrupted(ckpt if saved else None, int(saved["num_timesteps"]) if saved else 0) from None
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    checkpoint.save()
    if validation is not None and remaining > 0:
        validation.validate()
    save_agent(out, model, vecnormalize, residual, extra())
    split = timing.split() if timing.model is not None else {}
    summary = {
        "env_id": cfg.env_id,
        "scenario": cfg.scenario,
        "num_timesteps": int(model.num_timesteps),
        "total_timesteps": total,
        "wall_s": wall,
        "cpu_s": cpu,  # CPU time of this process (all its threads) over the same span as wall_s
        "throughput": split,
        "command": command if command is not None else " ".join(sys.argv),
        "validation": validation.history if validation is not None else [],
    }
    write_text(out / "summary.json", json.dumps(summary, indent=2))
    write_text(out / "throughput.json", json.dumps(split, indent=2))
    venv.close()
    log(f"done: {model.num_timesteps} steps in {wall:.0f} s; time split {json.dumps(_rounded(split))}")
    return summary


def _rounded(d: dict[str, float]) -> dict[str, float]:
    return {k: round(v, 3) for k, v in d.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m train.ppo",
        description=__doc__.split("\n\n")[0],
        epilog="A shorter run: --total-timesteps N (e.g. --total-timesteps 20000; the config's n_timesteps is the "
        "default, and N is rounded up to whole rollouts, n_steps x n_envs). A run stopped with Ctrl-C keeps its "
        "checkpoint and prints the --resume command; --resume --total-timesteps N also lengthens or shortens it.",
    )
    parser.add_argument("--config", required=True, help="RL-Zoo YAML config (train/configs/*.yaml)")
    parser.add_argument("--resume", action="store_true", help="continue from DIR/checkpoint")
    parser.add_argument(
        "--total-timesteps",
        type=int,
        default=None,
        metavar="N",
        help="train N steps in all instead of the config's n_timesteps (to shorten a run)",
    )
    parser.add_argument("--out", default=None, help="output folder (default: train.out or runs/train/<stem>)")
    args = parser.parse_args(argv)
    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    out = Path(args.out or cfg.train["out"] or Path("runs") / "train" / Path(args.config).stem)
    command = "python -m train.ppo " + shlex.join(sys.argv[1:] if argv is None else argv)
    log = lambda s: print(s, flush=True)  # noqa: E731
    try:
        train(cfg, out, resume=args.resume, total_timesteps=args.total_timesteps, log=log, command=command)
    except (ConfigError, FileNotFoundError, RunLocked) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except TrainingInterrupted as e:
        again = ["python", "-m", "train.ppo", "--config", args.config, "--out", str(out)]
        again += ["--total-timesteps", str(args.total_timesteps)] if args.total_timesteps is not None else []
        if e.checkpoint is None:
            print(f"interrupted: no checkpoint yet in {out}; start again with: {shlex.join(again)}", file=sys.stderr)
        else:
            print(
                f"interrupted: the checkpoint {e.checkpoint} holds {e.num_timesteps:,} steps; resume with: "
                f"{shlex.join([*again, '--resume'])}",
                file=sys.stderr,
            )
        return 130
    except KeyboardInterrupt:
        print(f"interrupted before training started; nothing was written to {out}", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
