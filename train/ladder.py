"""``python -m train.ladder``: learning curves of a ``train.ppo`` config on a ladder of easier scenarios (issue 19).

Each rung is a set of scenario overrides on top of the config's ``env_kwargs`` (:data:`RUNGS`, fixed before any
measurement). For every rung and training seed, ``train.ppo``'s env and model (:func:`train.ppo.build_env`,
:func:`train.ppo.make_model`) are trained in ``--points`` equal chunks of ``model.learn``; before the first chunk
and after each, the deterministic policy is evaluated on the first ``--eval-episodes`` seeds of the ``validation``
split in one native batch (sub-env i on seed 9000 + i, exactly the world of ``env.reset(seed=9000 + i)``), and the
mean over episodes of the time-averaged tr P is the curve's point. The same seeds give the references: the greedy
J_tgt planner (``planner_actions("tgt")``, = ``greedy_tgt``), a uniform random action (``random``; its draws are
not the harness's ``RandomPolicy``'s, the distribution is), and standing still (``zero``, the untrained actor's
near-zero mean action).

Outputs in ``--out``: ``<rung>/seed<k>.json`` per run (a finished run is skipped: the ladder resumes by run),
``ladder.json`` (every curve and reference), ``ladder.md`` (a table: rung, references, mean of the training seeds
at each point, min-max over seeds) and ``ladder.png`` (mean and min-max band per rung, references dashed).

    python -m train.ladder --config train/configs/tracking_ppo.yaml --seeds 3 --steps 40960 --points 4
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RUNGS", "evaluate_batched", "references", "run_rung"]

#: Rung name -> scenario overrides on top of the config's env_kwargs, easiest first. ``threshold_db=-200``: every
#: packet is received (no drops: the link and the channel maps no longer matter); ``process_cov=1e-4 I``: a
#: near-static target (0.01 m per step instead of 0.2; exactly 0 is refused by the filter's conditioning check).
RUNGS: dict[str, dict[str, Any]] = {
    "connected_static": {"threshold_db": -200.0, "process_cov": (1e-4, 0.0, 0.0, 1e-4)},
    "connected": {"threshold_db": -200.0},
    "static": {"process_cov": (1e-4, 0.0, 0.0, 1e-4)},
    "paper": {},
}


def _venv(env_id: str, n: int, kwargs: dict[str, Any]):
    import commaware  # noqa: F401 (registers the ids)
    import gymnasium as gym

    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def evaluate_batched(env_id: str, kwargs: dict[str, Any], seeds: list[int], act: Any) -> np.ndarray:
    """Mean tr P(t|t) over each episode (``EpisodeRecord.mean_trace_p``) of ``act(obs, venv) -> actions`` on
    ``seeds``, one sub-env per seed (every episode has the same length, so they end together)."""
    venv = _venv(env_id, len(seeds), kwargs)
    obs, _ = venv.reset(seed=[int(s) for s in seeds])
    total = np.zeros(len(seeds))
    steps = 0
    while True:
        obs, _, terminated, truncated, info = venv.step(np.asarray(act(obs, venv), dtype=np.float32))
        steps += 1
        if np.any(terminated | truncated):  # autoreset in the same step: the last info is the final one
            total += info["final_info"]["trace_p"]
            break
        total += info["trace_p"]
    venv.close()
    return total / steps


def references(env_id: str, kwargs: dict[str, Any], seeds: list[int]) -> dict[str, np.ndarray]:
    """tr P of greedy J_tgt, uniform random actions (generator seeded 0) and standing still on ``seeds``."""
    rng = np.random.default_rng(0)
    return {
        "greedy_tgt": evaluate_batched(env_id, kwargs, seeds, lambda o, v: v.unwrapped.planner_actions("tgt")),
        "random": evaluate_batched(env_id, kwargs, seeds, lambda o, v: rng.uniform(-1, 1, (len(seeds), 2))),
        "zero": evaluate_batched(env_id, kwargs, seeds, lambda o, v: np.zeros((len(seeds), 2))),
    }


def _policy_act(model: Any, vecnormalize: Any):
    def act(obs: dict[str, np.ndarray], _venv: Any) -> np.ndarray:
        o = vecnormalize.normalize_obs(obs) if vecnormalize is not None else obs
        action, _ = model.predict(o, deterministic=True)
        return np.clip(action, -1.0, 1.0)

    return act


def run_rung(cfg: Any, overrides: dict[str, Any], seed: int, steps: int, points: int, seeds: list[int], log=print):
    """Trains the config with ``overrides`` from training seed ``seed``; returns the curve (steps, tr P per
    validation seed at each point) and the wall time."""
    import copy

    from stable_baselines3.common.vec_env import VecNormalize

    from train.ppo import build_env, make_model

    cfg = copy.deepcopy(cfg)
    cfg.hyperparams["env_kwargs"] = {**cfg.hyperparams.get("env_kwargs", {}), **overrides}
    cfg.train["seed"] = seed
    kwargs = dict(cfg.hyperparams["env_kwargs"])
    venv, _, _, _ = build_env(cfg, seed)
    vecnormalize = venv if isinstance(venv, VecNormalize) else None
    model = make_model(cfg, venv)
    rollout = int(cfg.hyperparams.get("n_steps", 2048)) * int(cfg.hyperparams["n_envs"])
    chunk = -(-steps // points // rollout) * rollout
    curve = {"steps": [0], "trace_p": [evaluate_batched(cfg.env_id, kwargs, seeds, _policy_act(model, vecnormalize))]}
    t0 = time.perf_counter()
    train_s = 0.0
    for _ in range(points):
        t1 = time.perf_counter()
        model.learn(chunk, reset_num_timesteps=False, progress_bar=False)
        train_s += time.perf_counter() - t1
        curve["steps"].append(int(model.num_timesteps))
        curve["trace_p"].append(evaluate_batched(cfg.env_id, kwargs, seeds, _policy_act(model, vecnormalize)))
        log(f"  seed {seed}: {model.num_timesteps} steps, validation tr P {curve['trace_p'][-1].mean():.3f}")
    venv.close()
    return {
        "seed": seed,
        "steps": curve["steps"],
        "trace_p": [v.tolist() for v in curve["trace_p"]],
        "mean_trace_p": [float(v.mean()) for v in curve["trace_p"]],
        "train_s": train_s,
        "wall_s": time.perf_counter() - t0,
    }


def _table(result: dict[str, Any]) -> str:
    lines = []
    for rung, data in result["rungs"].items():
        runs = data["runs"]
        if not runs:
            continue
        refs = ", ".join(f"{k} {np.mean(v):.3f}" for k, v in data["references"].items())
        lines.append(f"**{rung}** (`{data['overrides']}`; {refs}; {len(runs)} training seeds)\n")
        lines.append("| steps | " + " | ".join(str(s) for s in runs[0]["steps"]) + " |")
        lines.append("|---|" + "---:|" * len(runs[0]["steps"]))
        m = np.array([r["mean_trace_p"] for r in runs])
        cells = [f"{m[:, j].mean():.3f} [{m[:, j].min():.3f}, {m[:, j].max():.3f}]" for j in range(m.shape[1])]
        lines.append("| tr P, mean [min, max] over seeds | " + " | ".join(cells) + " |")
        refs_mean = {k: float(np.mean(v)) for k, v in data["references"].items()}
        if {"zero", "greedy_tgt"} <= set(refs_mean) and refs_mean["zero"] != refs_mean["greedy_tgt"]:
            closed = (refs_mean["zero"] - m[:, -1].mean()) / (refs_mean["zero"] - refs_mean["greedy_tgt"])
            lines.append(f"\nAt the end: {100 * closed:.0f} % of the gap from standing still to greedy J_tgt closed.")
        train_min = sum(r["train_s"] for r in runs) / 60
        lines.append(
            f"\n(training wall time {train_min:.1f} min for the {len(runs)} runs, one core, evaluations excluded)\n"
        )
    return "\n".join(lines)


def _plot(result: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rungs = [(k, v) for k, v in result["rungs"].items() if v["runs"]]
    fig, axes = plt.subplots(1, len(rungs), figsize=(4 * len(rungs), 3.2), squeeze=False)
    for ax, (rung, data) in zip(axes[0], rungs, strict=True):
        steps = np.array(data["runs"][0]["steps"]) / 1000
        m = np.array([r["mean_trace_p"] for r in data["runs"]])
        ax.plot(steps, m.mean(axis=0), "k-o", ms=3, label=f"PPO (mean of {len(m)})")
        ax.fill_between(steps, m.min(axis=0), m.max(axis=0), color="k", alpha=0.2, label="min-max over seeds")
        for (name, values), color in zip(data["references"].items(), ("C0", "C3", "C2"), strict=False):
            ax.axhline(np.mean(values), color=color, ls="--", lw=1, label=name)
        ax.set_title(rung)
        ax.set_xlabel("training steps [k]")
        ax.set_yscale("log")
    axes[0][0].set_ylabel(f"validation tr P [m^2] ({result['eval_episodes']} seeds)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    import torch

    from baselines.results import write_text
    from baselines.seeds import VALIDATION
    from train.config import ConfigError, load_config

    parser = argparse.ArgumentParser(prog="python -m train.ladder", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--rungs", default=",".join(RUNGS), help=f"comma-separated, of {','.join(RUNGS)}")
    parser.add_argument("--seeds", type=int, default=3, help="training seeds: train.seed + 1000 k, k < N")
    parser.add_argument("--steps", type=int, default=40960, help="training steps per run")
    parser.add_argument("--points", type=int, default=4, help="evaluations after the start")
    parser.add_argument("--eval-episodes", type=int, default=100, help="first N validation seeds")
    parser.add_argument("--out", default="runs/ladder")
    args = parser.parse_args(argv)
    rungs = [r for r in args.rungs.split(",") if r]
    bad = [r for r in rungs if r not in RUNGS]
    if bad or not 1 <= args.seeds <= 9:
        print(f"error: unknown --rungs {bad} (valid: {', '.join(RUNGS)}) or --seeds not in 1..9", file=sys.stderr)
        return 2
    try:
        cfg = load_config(args.config)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    torch.set_num_threads(int(cfg.train["torch_threads"]))
    out = Path(args.out)
    seeds = list(VALIDATION.seeds(args.eval_episodes))
    command = "python -m train.ladder " + " ".join(sys.argv[1:] if argv is None else argv)
    result: dict[str, Any] = {"config": args.config, "command": command, "eval_episodes": len(seeds), "rungs": {}}
    for rung in rungs:
        folder = out / rung
        folder.mkdir(parents=True, exist_ok=True)
        kwargs = {**cfg.env_kwargs, **RUNGS[rung]}
        ref_file = folder / "references.json"
        if ref_file.is_file():
            refs = {k: np.asarray(v) for k, v in json.loads(ref_file.read_text()).items()}
        else:
            refs = references(cfg.env_id, kwargs, seeds)
            write_text(ref_file, json.dumps({k: v.tolist() for k, v in refs.items()}))
        print(f"{rung}: " + ", ".join(f"{k} {v.mean():.3f}" for k, v in refs.items()), flush=True)
        runs = []
        for k in range(args.seeds):
            seed = int(cfg.train["seed"]) + 1000 * k
            path = folder / f"seed{seed}.json"
            if path.is_file():
                runs.append(json.loads(path.read_text()))
                continue
            run = run_rung(cfg, RUNGS[rung], seed, args.steps, args.points, seeds, log=lambda s: print(s, flush=True))
            write_text(path, json.dumps(run))
            runs.append(run)
        result["rungs"][rung] = {
            "overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in RUNGS[rung].items()},
            "references": {k: v.tolist() for k, v in refs.items()},
            "runs": runs,
        }
        write_text(out / "ladder.json", json.dumps(result))
        write_text(out / "ladder.md", f"`{command}`\n\n" + _table(result))
        _plot(result, out / "ladder.png")
    print(_table(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
