"""``python -m train.exit --config train/configs/exit_tracking.yaml [--out DIR] [--resume] [--export DEST]``.

Expert iteration of the beam search's learned leaf value (``planning::value``; ARCHITECTURE.md sec. 10):

1. roll out the search (``nonmyopic`` at H, B of the config) with the current value V_i on fresh ``train`` seeds
   (the native vector env, one Rust call a step: ``planner_leaves`` returns every sub-env's action and the features
   of its chosen final path), and record each decision's leaf features f_t with the return that followed the leaf,
   ``y_t = sum_{s > t + H} tr P(s|s) / T`` [m^2] (its share of the episode's mean tr P);
2. fit a small tanh MLP ``y_hat(f)`` to every sample so far (dataset aggregation), full-batch Adam on the
   standardised targets, with 20 % of the episodes held out (its held-out MSE and R^2 are logged);
3. V_(i+1) = -lambda * y_hat for each lambda of the config's grid (the search maximises objective + V: a leaf with
   less tr P to come scores more); each is validated on the ``validation`` split, paired with the search without a
   value on the same seeds; the best (iteration, lambda) by validation mean tr P is kept in ``DIR/best``.

Iteration 0 rolls out the search without a value. Every iteration ends with a checkpoint (``DIR/state.json``, the data
``DIR/data.npz``, the values ``DIR/iter_<i>/lambda_<l>/``), written atomically; ``--resume`` continues after the last
one (with more ``iterations`` in the config, it extends the run). TensorBoard logs in ``DIR/tb``, a tqdm bar over the
episodes. ``--export DEST`` writes the best value's folder (``value.json`` with ``made_by``: the config, the command,
the iteration, lambda, its validation numbers and fit) to DEST, e.g.
``train/agents/TargetTracking-v0_paper_tracking_value``; evaluate it with ``baselines.evaluate --policies
nonmyopic,nonmyopic:value=DEST,horizon=12,beam_width=16``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import commaware
import gymnasium as gym
import numpy as np
import yaml

from baselines.evaluate import _git
from baselines.leaf_value import VALUE_FILE, load_value, write_value
from baselines.results import atomic_write, replace_folder, write_json
from baselines.seeds import TRAIN, VALIDATION

__all__ = ["ExitConfig", "fit_value", "load_exit_config", "main", "returns_after_leaf", "rollout", "train"]


@dataclass(frozen=True)
class ExitConfig:
    """The ``exit`` section of a config file (every key optional but ``scenario``)."""

    scenario: str
    env_id: str = "commaware/TargetTracking-v0"
    objective: str = "tgt"
    horizon: int = commaware.NONMYOPIC_HORIZON
    beam_width: int = commaware.NONMYOPIC_BEAM_WIDTH
    iterations: int = 4
    episodes_per_iteration: int = 16
    validation_episodes: int = 16
    n_envs: int = 8
    hidden: tuple[int, ...] = (32, 32)
    epochs: int = 400
    lr: float = 3e-3
    weight_decay: float = 1e-4
    holdout: float = 0.2
    lambdas: tuple[float, ...] = (0.01, 0.03, 0.1)
    seed: int = 0
    overrides: dict[str, Any] = field(default_factory=dict)


def load_exit_config(path: str | Path) -> ExitConfig:
    """The :class:`ExitConfig` of ``path``'s ``exit`` section; a ValueError names an unknown or bad key."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    section = data.get("exit")
    if not isinstance(section, dict):
        raise ValueError(f"invalid config {path}: needs a mapping 'exit'")
    known = {f.name for f in fields(ExitConfig)}
    unknown = sorted(set(section) - known)
    if unknown:
        raise ValueError(
            f"invalid config {path}: unknown key(s) {', '.join(unknown)} of 'exit'; valid: {sorted(known)}"
        )
    if "scenario" not in section:
        raise ValueError(f"invalid config {path}: 'exit' needs 'scenario'")
    for key in ("hidden", "lambdas"):
        if key in section:
            section[key] = tuple(section[key])
    cfg = ExitConfig(**section)
    for key in ("horizon", "beam_width", "iterations", "episodes_per_iteration", "validation_episodes", "n_envs"):
        value = getattr(cfg, key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"invalid {key} in {path}: a positive integer, got {value!r}")
    if cfg.horizon < 2:
        raise ValueError(f"invalid horizon in {path}: a leaf value needs horizon >= 2")
    if not cfg.lambdas or any(not (float(v) > 0) for v in cfg.lambdas):
        raise ValueError(f"invalid lambdas in {path}: a non-empty list of positive numbers, got {cfg.lambdas!r}")
    if not 0 < cfg.holdout < 1:
        raise ValueError(f"invalid holdout in {path}: in (0, 1), got {cfg.holdout!r}")
    return cfg


def returns_after_leaf(trace_p: np.ndarray, horizon: int) -> np.ndarray:
    """``y_t = sum_{s > t + H} tr P(s|s) / T`` for the decisions t = 0..T-1 of one episode (``trace_p[k]`` is
    tr P after step k + 1) [m^2]."""
    trace_p = np.asarray(trace_p, dtype=np.float64)
    n = len(trace_p)
    tail = np.concatenate([np.cumsum(trace_p[::-1])[::-1], [0.0]])  # tail[k] = sum trace_p[k:]
    return tail[np.minimum(np.arange(n) + horizon, n)] / n


def rollout(
    cfg: ExitConfig,
    first_seed: int,
    n_episodes: int,
    value: commaware.LeafValue | None,
    progress: Any = None,
) -> dict[str, np.ndarray]:
    """Episodes ``first_seed .. first_seed + n_episodes - 1`` of the search with ``value`` (None: without), on the
    native vector env in blocks of ``n_envs``: per decision the chosen leaf's ``features`` and the return after it
    (``targets``), its ``episode`` seed; per episode ``mean_trace_p`` (as ``baselines.runner`` computes it)."""
    feats, targets, episodes, means = [], [], [], []
    for start in range(0, n_episodes, cfg.n_envs):
        n = min(cfg.n_envs, n_episodes - start)
        venv = gym.make_vec(
            cfg.env_id,
            num_envs=n,
            vectorization_mode="vector_entry_point",
            scenario=cfg.scenario,
            num_threads=1,
            **cfg.overrides,
        )
        try:
            venv.reset(seed=first_seed + start)
            steps = venv.unwrapped.scenario.to_dict()["max_episode_steps"]
            f = np.empty((steps, n, len(commaware.LEAF_FEATURES)))
            tr = np.empty((steps, n))
            for t in range(steps):
                d = venv.unwrapped.planner_leaves(cfg.objective, None, cfg.horizon, cfg.beam_width, value)
                f[t] = d["features"]
                _, _, _, _, info = venv.step(d["actions"])
                tr[t] = info["trace_p"]
        finally:
            venv.close()
        for i in range(n):
            feats.append(f[:, i])
            targets.append(returns_after_leaf(tr[:, i], cfg.horizon))
            episodes.append(np.full(steps, first_seed + start + i))
            means.append(float(np.mean(tr[:, i])))
        if progress is not None:
            progress.update(n)
    return {
        "features": np.concatenate(feats),
        "targets": np.concatenate(targets),
        "episode": np.concatenate(episodes),
        "mean_trace_p": np.asarray(means),
    }


def fit_value(cfg: ExitConfig, data: dict[str, np.ndarray], seed: int) -> dict[str, Any]:
    """Fits ``y_hat(f)`` (tanh MLP, ``cfg.hidden``) to ``data`` with the episodes of a ``cfg.holdout`` share held
    out; returns the weights (``weights``, ``biases`` as numpy, the first layer's input the standardised features),
    the normalisation (``feature_mean``, ``feature_std``, ``y_mean``, ``y_std``) and the fit (``holdout_mse``, its
    R^2 against the constant ``y_mean``, ``train_mse``) [m^2, m^4]."""
    import torch

    torch.set_num_threads(1)
    x, y, ep = data["features"], data["targets"], data["episode"]
    rng = np.random.default_rng(seed)
    uniq = np.unique(ep)
    held = set(rng.choice(uniq, size=max(1, round(cfg.holdout * len(uniq))), replace=False).tolist())
    test = np.isin(ep, list(held))
    train_x, train_y = x[~test], y[~test]
    mean, std = train_x.mean(axis=0), train_x.std(axis=0)
    std = np.where(std > 1e-9, std, 1.0)
    y_mean, y_std = float(train_y.mean()), float(train_y.std()) or 1.0
    torch.manual_seed(seed)
    dims = [x.shape[1], *cfg.hidden, 1]
    layers: list[torch.nn.Module] = []
    for i in range(len(dims) - 1):
        layers.append(torch.nn.Linear(dims[i], dims[i + 1], dtype=torch.float64))
        if i < len(dims) - 2:
            layers.append(torch.nn.Tanh())
    net = torch.nn.Sequential(*layers)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    tx = torch.from_numpy((train_x - mean) / std)
    ty = torch.from_numpy((train_y - y_mean) / y_std)
    for _ in range(cfg.epochs):
        opt.zero_grad()
        loss = torch.mean((net(tx)[:, 0] - ty) ** 2)
        loss.backward()
        opt.step()
    with torch.no_grad():
        pred = net(torch.from_numpy((x - mean) / std))[:, 0].numpy() * y_std + y_mean
    linears = [m for m in net if isinstance(m, torch.nn.Linear)]
    mse = float(np.mean((pred[test] - y[test]) ** 2))
    var = float(np.mean((y[test] - y_mean) ** 2))
    return {
        "weights": [m.weight.detach().numpy().copy() for m in linears],
        "biases": [m.bias.detach().numpy().copy() for m in linears],
        "feature_mean": mean,
        "feature_std": std,
        "y_mean": y_mean,
        "y_std": y_std,
        "holdout_mse": mse,
        "holdout_r2": 1.0 - mse / var if var > 0 else float("nan"),
        "train_mse": float(np.mean((pred[~test] - y[~test]) ** 2)),
        "n_train": int((~test).sum()),
        "n_holdout": int(test.sum()),
    }


#: The fit's numbers kept in the history.
FIT_KEYS = ("holdout_mse", "holdout_r2", "train_mse", "n_train", "n_holdout", "y_mean", "y_std")


def _save_npz(path: Path, data: dict[str, np.ndarray]) -> None:
    atomic_write(path, lambda f: np.savez(f, **data))


def train(config: str | Path, out: str | Path, resume: bool = False, quiet: bool = False) -> dict[str, Any]:
    """Runs (or, with ``resume``, continues) the expert iteration of ``config`` in ``out``; returns the state."""
    from torch.utils.tensorboard import SummaryWriter
    from tqdm import tqdm

    cfg = load_exit_config(config)
    out = Path(out)
    state_file = out / "state.json"
    if resume:
        if not state_file.is_file():
            raise FileNotFoundError(f"--resume: no checkpoint in {out} (state.json missing)")
        state = json.loads(state_file.read_text())
        now = json.loads(json.dumps(asdict(cfg)))
        if {k: v for k, v in state["config"].items() if k != "iterations"} != {
            k: v for k, v in now.items() if k != "iterations"
        }:
            raise ValueError(f"--resume: the config of {out} is not {config}'s (only 'iterations' may change)")
        state["config"] = now
        with np.load(out / "data.npz") as z:
            data = {k: z[k] for k in z.files}
    else:
        if state_file.exists():
            raise FileExistsError(f"{out} holds a run (state.json): --resume it or choose another --out")
        out.mkdir(parents=True, exist_ok=True)
        state = {
            "config": json.loads(json.dumps(asdict(cfg))),
            "done": 0,
            "history": [],
            "best": None,
            "baseline": None,
            "command": shlex.join([sys.executable, "-m", "train.exit", *sys.argv[1:]]),
            "commit": _git("rev-parse", "HEAD") or "unknown",
        }
        data = {}
    writer = SummaryWriter(str(out / "tb"))
    per_iter = cfg.episodes_per_iteration + cfg.validation_episodes * len(cfg.lambdas)
    total = cfg.iterations * per_iter + cfg.validation_episodes
    bar = tqdm(
        total=total,
        initial=state["done"] * per_iter + (cfg.validation_episodes if state["baseline"] else 0),
        unit="ep",
        disable=quiet,
        desc="exit",
    )
    try:
        if state["baseline"] is None:
            base = rollout(cfg, VALIDATION.seeds(cfg.validation_episodes)[0], cfg.validation_episodes, None, bar)
            state["baseline"] = base["mean_trace_p"].tolist()
            write_json(state_file, state)
        baseline = np.asarray(state["baseline"])
        last = state.get("best_of_last")
        value = None if last is None else load_value(last)
        for it in range(state["done"], cfg.iterations):
            t0 = time.time()
            seeds = TRAIN.seeds(cfg.episodes_per_iteration, offset=it * cfg.episodes_per_iteration)
            new = rollout(cfg, seeds[0], len(seeds), value, bar)
            writer.add_scalar("rollout/mean_trace_p", float(new["mean_trace_p"].mean()), it)
            data = {k: np.concatenate([data[k], new[k]]) if data else new[k] for k in new}
            fit = fit_value(cfg, data, cfg.seed + it)
            for key in ("holdout_mse", "holdout_r2", "train_mse"):
                writer.add_scalar(f"fit/{key}", fit[key], it)
            row: dict[str, Any] = {
                "iteration": it,
                "rollout_mean_trace_p": float(new["mean_trace_p"].mean()),
                "samples": len(data["targets"]),
                **{k: fit[k] for k in FIT_KEYS},
                "validation": {},
            }
            best_here = None
            for lam in cfg.lambdas:
                folder = out / f"iter_{it}" / f"lambda_{lam:g}"
                made_by = {
                    "command": state["command"],
                    "commit": state["commit"],
                    "config": state["config"],
                    "iteration": it,
                    "lambda": lam,
                    "target": "sum_{s > t+H} tr P(s|s) / T [m^2]; V = -lambda * y_hat",
                    "fit": {k: row[k] for k in ("holdout_mse", "holdout_r2", "train_mse", "n_train", "n_holdout")},
                }
                write_value(
                    folder,
                    fit["weights"],
                    fit["biases"],
                    fit["feature_mean"],
                    fit["feature_std"],
                    -lam * fit["y_std"],
                    -lam * fit["y_mean"],
                    made_by,
                )
                val = rollout(
                    cfg, VALIDATION.seeds(cfg.validation_episodes)[0], cfg.validation_episodes, load_value(folder), bar
                )["mean_trace_p"]
                diff = val - baseline
                entry = {
                    "mean_trace_p": float(val.mean()),
                    "baseline": float(baseline.mean()),
                    "paired_diff": float(diff.mean()),
                    "paired_diff_se": float(diff.std(ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else 0.0,
                }
                row["validation"][f"{lam:g}"] = entry
                writer.add_scalar(f"validation/mean_trace_p_lambda_{lam:g}", entry["mean_trace_p"], it)
                if best_here is None or entry["mean_trace_p"] < best_here[1]["mean_trace_p"]:
                    best_here = (folder, entry, lam)
                if state["best"] is None or entry["mean_trace_p"] < state["best"]["mean_trace_p"]:
                    state["best"] = {"folder": str(folder), "iteration": it, "lambda": lam, **entry}
                    replace_folder(out / "best", lambda tmp, src=folder: shutil.copytree(src, tmp, dirs_exist_ok=True))
            assert best_here is not None
            # The next rollouts use this iteration's best value on validation.
            state["best_of_last"] = str(best_here[0])
            value = load_value(best_here[0])
            row["seconds"] = time.time() - t0
            writer.add_scalar("validation/best_mean_trace_p", state["best"]["mean_trace_p"], it)
            state["history"].append(row)
            state["done"] = it + 1
            _save_npz(out / "data.npz", data)
            write_json(state_file, state)
            if not quiet:
                v = row["validation"]
                tqdm.write(
                    f"iteration {it}: rollout tr P {row['rollout_mean_trace_p']:.3f}, fit R^2 {row['holdout_r2']:.3f} "
                    f"(held-out MSE {row['holdout_mse']:.4g}), validation "
                    + ", ".join(f"lambda {k}: {e['mean_trace_p']:.3f} ({e['paired_diff']:+.3f})" for k, e in v.items())
                    + f" vs {float(baseline.mean()):.3f} without; {row['seconds']:.0f} s"
                )
    finally:
        bar.close()
        writer.close()
    return state


def export(out: str | Path, dest: str | Path) -> Path:
    """Writes the best value of the run in ``out`` (``out/best``) to ``dest`` with its record."""
    out, dest = Path(out), Path(dest)
    state = json.loads((out / "state.json").read_text())
    if state.get("best") is None:
        raise ValueError(f"{out} has no validated value yet")
    src = json.loads((out / "best" / VALUE_FILE).read_text())
    made_by = {
        **src["made_by"],
        "validation": {k: state["best"][k] for k in state["best"] if k != "folder"},
        "history": state["history"],
        "exported_from": str(out),
    }
    return write_value(
        dest,
        [np.asarray(layer["weight"]) for layer in src["layers"]],
        [np.asarray(layer["bias"]) for layer in src["layers"]],
        np.asarray(src["feature_mean"]),
        np.asarray(src["feature_std"]),
        src["out_scale"],
        src["out_offset"],
        made_by,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.exit", description=__doc__.split("\n\n")[1])
    parser.add_argument("--config", required=True, help="a YAML file with an 'exit' section")
    parser.add_argument("--out", default=None, help="run folder (default runs/exit_<config name>)")
    parser.add_argument("--resume", action="store_true", help="continue after the last finished iteration")
    parser.add_argument("--export", default=None, metavar="DEST", help="write the run's best value to DEST and stop")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    out = Path(args.out or f"runs/exit_{Path(args.config).stem}")
    if args.export:
        print(export(out, args.export))
        return 0
    try:
        state = train(args.config, out, resume=args.resume, quiet=args.quiet)
    except KeyboardInterrupt:
        print(f"stopped; continue with: python -m train.exit --config {args.config} --out {out} --resume")
        return 130
    print(json.dumps(state["best"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
