"""``python -m train.sweep --config train/configs/<name>.yaml --seeds 5 [--search random|grid|none] ...``.

Training sweeps on Ray Tune: one ``train.ppo`` trial per (search point, training seed), each ending with the
paired evaluation of its agent against ``greedy_tot`` on the first seeds of the dev split (``baselines.seeds``;
``baselines.evaluate``), then a summary per search point over the training seeds. The search space is the
config's ``sweep`` section (see :mod:`train.config`); seed i of ``--seeds N`` trains with ``train.seed + 1000 i``
(training seed blocks far apart, inside the train split, below the validation seeds 9000..).

``--search``: ``random`` (the default when the config has a ``sweep`` section) draws ``--samples`` points
(default ``sweep.num_samples``) from every spec; ``grid`` runs every combination of the ``choice`` specs (ranges
are an error); ``none`` trains the config's own values. Every search point runs with every seed (the draws are
shared by the seeds: Tune's ``constant_grid_search``), and the draws are seeded (``--search-seed``).

Sweep folder ``STORAGE/NAME`` (default ``runs/sweep/<config stem>``): Tune's experiment state, one folder per
trial (Tune's ``checkpoint_*``, ``config.yaml`` (the trial's config), ``run/`` (the ``train.ppo`` run folder,
with ``run/eval/`` the dev evaluation)), ``sweep.json`` (the sweep's settings), and, written atomically at the
end, ``trials.csv`` (one row per trial), ``summary.csv`` / ``summary.md`` (per search point: mean and 95 %
bootstrap CI over training seeds of the agent's tr P and of its paired difference to greedy_tot) and
``sweep.png``. A trial reports every ``train.ppo`` checkpoint to Tune; ``--resume`` restores a killed sweep
(``Tuner.restore``), and each unfinished trial continues from its last reported checkpoint to the same total
number of steps (``train.ppo --resume``).
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from baselines.results import write_text
from baselines.seeds import DEV, VALIDATION
from train.config import ConfigError, TrainConfig, load_config, parse_config, with_overrides

__all__ = [
    "SEARCHES",
    "SEED_STRIDE",
    "Sweep",
    "main",
    "param_space",
    "plan_sweep",
    "run_sweep",
    "summarize",
    "training_seeds",
    "write_summary",
]

SEARCHES = ("random", "grid", "none")
#: Training seed i of a sweep is ``train.seed + SEED_STRIDE * i``.
SEED_STRIDE = 1000
#: First validation seed (train.callbacks): training seed blocks stay below it.
VALIDATION_SEED0 = VALIDATION.start
REFERENCE = "greedy_tot"
SEED_KEY = "train.seed"


def training_seeds(cfg: TrainConfig, n: int) -> list[int]:
    """The ``train.seed`` of each of ``n`` training seeds (``ConfigError`` if a block reaches 9000)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"invalid --seeds: a positive integer, got {n!r}")
    seeds = [int(cfg.train["seed"]) + SEED_STRIDE * i for i in range(n)]
    if seeds[-1] + int(cfg.hyperparams["n_envs"]) > VALIDATION_SEED0:
        most = (VALIDATION_SEED0 - int(cfg.hyperparams["n_envs"]) - int(cfg.train["seed"])) // SEED_STRIDE + 1
        raise ConfigError(
            f"--seeds {n}: seed {seeds[-1]} + n_envs reaches the validation seeds ({VALIDATION_SEED0}); "
            f"at most {most} seeds from train.seed {cfg.train['seed']}"
        )
    return seeds


def param_space(cfg: TrainConfig, search: str, n_seeds: int) -> dict[str, Any]:
    """Tune's ``param_space``: ``train.seed`` as a grid over the training seeds, plus the config's ``sweep``
    specs as Tune samplers (``random``) or grids (``grid``; only ``choice`` specs can be gridded)."""
    from ray import tune

    if search not in SEARCHES:
        raise ConfigError(f"invalid --search {search!r}; valid: {', '.join(SEARCHES)}")
    space: dict[str, Any] = {SEED_KEY: tune.grid_search(training_seeds(cfg, n_seeds))}
    if search == "none":
        return space
    if cfg.sweep is None:
        raise ConfigError(f"{cfg.path}: --search {search} needs a sweep section in the config (or --search none)")
    for key, spec in cfg.sweep.items():
        if key == "num_samples":
            continue
        ((kind, arg),) = spec.items()
        if search == "grid":
            if kind != "choice":
                raise ConfigError(f"{cfg.path}: sweep.{key}: a {kind} range has no grid (--search grid needs choice)")
            space[key] = tune.grid_search(list(arg))
        else:
            space[key] = tune.choice(list(arg)) if kind == "choice" else getattr(tune, kind)(*arg)
    return space


# --- The trial (runs in a Ray worker) ------------------------------------------------------------------------


def _trial(params: dict[str, Any], settings: Mapping[str, Any]) -> None:
    """One Tune trial: ``train.ppo`` with ``params`` into the trial's ``run/`` (from Tune's checkpoint if it has
    one), every checkpoint reported to Tune, then the paired evaluation on dev seeds as the final metrics."""
    from ray import tune

    from train.ppo import train

    # Tune runs each trial in its own working directory and syncs it to the trial's folder in the storage.
    trial = Path.cwd()
    run = trial / "run"
    params = {k: v.item() if hasattr(v, "item") else v for k, v in params.items()}  # numpy scalars of the samplers
    data = with_overrides(settings["config"], {**params, "train.progress_bar": False, "train.out": None})
    data.pop("sweep", None)
    path = trial / "config.yaml"
    write_text(path, yaml.safe_dump(data, sort_keys=False))
    cfg = load_config(path)
    restored = tune.get_checkpoint()
    if restored is not None:
        # A restored trial continues from its last reported checkpoint (to the same total number of steps).
        with restored.as_directory() as folder:
            shutil.rmtree(run / "checkpoint", ignore_errors=True)
            shutil.copytree(folder, run / "checkpoint")
    else:
        shutil.rmtree(run, ignore_errors=True)

    def report(folder: Path, progress: dict[str, Any]) -> None:
        metrics = {"num_timesteps": progress["num_timesteps"], "total_timesteps": progress["total_timesteps"]}
        tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(str(folder)))

    summary = train(
        cfg, run, resume=restored is not None, total_timesteps=settings["timesteps"], log=print, on_checkpoint=report
    )
    tune.report(
        {
            **_evaluate(cfg, run, settings),
            "num_timesteps": summary["num_timesteps"],
            "total_timesteps": summary["total_timesteps"],
        }
    )


def _evaluate(cfg: TrainConfig, run: Path, settings: Mapping[str, Any]) -> dict[str, Any]:
    """The paired evaluation of ``run/model.zip`` against greedy_tot on the first dev seeds (``run/eval/``)."""
    from baselines.evaluate import ScenarioSpec, evaluate
    from baselines.runner import default_preset

    agent = {"name": "sb3", "path": str(run / "model.zip"), "label": "agent"}
    result = evaluate(
        cfg.env_id,
        # The preset named explicitly: evaluate validates a None preset against another env's default.
        [ScenarioSpec(cfg.scenario or default_preset(cfg.env_id), cfg.overrides)],
        [agent, REFERENCE],
        episodes=int(settings["eval_episodes"]),
        split=DEV.name,  # choosing among trials is a decision: dev seeds, never test
        workers=_eval_workers(settings),
        out=run / "eval",
        reference=REFERENCE,
        progress=False,
        plots=False,
    )
    rows = {row["policy"]: row for row in result.summary}
    mine, ref = rows["agent"], rows[REFERENCE]
    return {
        "eval_episodes": int(mine["n_episodes"]),
        "agent_trace_p": mine["mean_trace_p"],
        "agent_trace_p_ci_low": mine["mean_trace_p_ci_low"],
        "agent_trace_p_ci_high": mine["mean_trace_p_ci_high"],
        f"{REFERENCE}_trace_p": ref["mean_trace_p"],
        "diff_trace_p": mine["diff_trace_p"],
        "diff_trace_p_ci_low": mine["diff_trace_p_ci_low"],
        "diff_trace_p_ci_high": mine["diff_trace_p_ci_high"],
        "win_fraction": mine["win_fraction"],
    }


#: Held-out episodes per policy from which a trial's evaluation uses its CPUs as worker processes (a spawned
#: worker first pays its imports, ~5 s on the 2-core machine of docs/performance.md).
EVAL_POOL_EPISODES = 20


def _eval_workers(settings: Mapping[str, Any]) -> int:
    """The evaluation's processes: the trial's CPUs, or 1 (in the trial's process) for short evaluations."""
    if int(settings["eval_episodes"]) < EVAL_POOL_EPISODES:
        return 1
    return max(1, int(settings["cpus_per_trial"]))


def _trial_dirname(trial: Any) -> str:
    return f"trial_{trial.trial_id}"


# --- The sweep (the driver) ----------------------------------------------------------------------------------


@dataclass
class Sweep:
    """A validated sweep: its folder, config, settings (``sweep.json``) and Tune search space."""

    folder: Path
    cfg: TrainConfig
    settings: dict[str, Any]
    space: dict[str, Any]
    resume: bool = False
    cpus_per_trial: float = 1.0
    max_concurrent: int = 0


def plan_sweep(
    config: str | Path,
    *,
    seeds: int | None = None,
    search: str | None = None,
    samples: int | None = None,
    search_seed: int | None = None,
    timesteps: int | None = None,
    eval_episodes: int | None = None,
    storage: str | Path = "runs/sweep",
    name: str | None = None,
    resume: bool = False,
    cpus_per_trial: float = 1.0,
    max_concurrent: int = 0,
) -> Sweep:
    """Validates a sweep (no Ray instance needed). Trial settings left ``None`` take their defaults, or with
    ``resume`` the ones stored in the sweep folder ``storage/name`` (default name: the config's stem).

    Raises:
        ConfigError: a bad config, sweep section or option (the message names it), a sweep folder that exists
            without ``resume`` (or is missing with it), or a trial setting that differs from the stored one.
    """
    from ray import tune

    folder = Path(storage).resolve() / (name or Path(config).stem)
    given = {
        "seeds": seeds,
        "search": search,
        "samples": samples,
        "search_seed": search_seed,
        "timesteps": timesteps,
        "eval_episodes": eval_episodes,
    }
    if resume:
        if not (folder / "sweep.json").is_file() or not tune.Tuner.can_restore(str(folder)):
            raise ConfigError(f"--resume: no sweep to resume in {folder}")
        settings = json.loads((folder / "sweep.json").read_text())
        changed = [f"{k} ({v!r}, was {settings[k]!r})" for k, v in given.items() if v is not None and v != settings[k]]
        if changed:
            raise ConfigError(f"--resume cannot change the trials: {', '.join(changed)}")
        cfg = parse_config(settings["config"], settings["config_path"])
    else:
        if folder.exists() and any(folder.iterdir()):
            raise ConfigError(f"sweep folder {folder} exists: --resume it, or give another --name / --storage")
        cfg = load_config(config)
        settings = _settings(cfg, given)
    if isinstance(cpus_per_trial, bool) or not isinstance(cpus_per_trial, int | float) or not cpus_per_trial > 0:
        raise ConfigError(f"invalid --cpus-per-trial: a positive number, got {cpus_per_trial!r}")
    if isinstance(max_concurrent, bool) or not isinstance(max_concurrent, int) or max_concurrent < 0:
        raise ConfigError(f"invalid --max-concurrent: a non-negative integer (0: no limit), got {max_concurrent!r}")
    space = param_space(cfg, settings["search"], settings["seeds"])
    return Sweep(folder, cfg, settings, space, resume, float(cpus_per_trial), max_concurrent)


def run_sweep(sweep: Sweep, verbose: int = 1) -> list[dict[str, Any]]:
    """Runs (or restores) ``sweep`` on the Ray instance this process is connected to (Tune starts a local one
    if none); writes the summary into the sweep folder and returns one record per trial: ``params``, ``path``,
    ``error`` (None or the message) and the :data:`TRIAL_METRICS` of its last report."""
    from ray import tune
    from ray.tune.search import BasicVariantGenerator

    folder, settings = sweep.folder, sweep.settings
    trainable = tune.with_resources(
        tune.with_parameters(_trial, settings={**settings, "cpus_per_trial": sweep.cpus_per_trial}),
        {"cpu": sweep.cpus_per_trial},
    )
    if sweep.resume:
        tuner = tune.Tuner.restore(str(folder), trainable, resume_errored=True)
    else:
        write_text(folder / "sweep.json", json.dumps(settings, indent=2) + "\n")
        searcher = BasicVariantGenerator(constant_grid_search=True, random_state=settings["search_seed"])
        tuner = tune.Tuner(
            trainable,
            param_space=sweep.space,
            tune_config=tune.TuneConfig(
                search_alg=searcher,
                num_samples=settings["samples"],
                max_concurrent_trials=sweep.max_concurrent or None,
                trial_dirname_creator=_trial_dirname,
            ),
            run_config=tune.RunConfig(
                name=folder.name,
                storage_path=str(folder.parent),
                # Every checkpoint is kept: Tune snapshots its experiment state every >= 10 s, and the checkpoint
                # the last snapshot of a killed sweep names must still exist (num_to_keep deletes older ones first).
                checkpoint_config=tune.CheckpointConfig(num_to_keep=None),
                sync_config=tune.SyncConfig(sync_artifacts=True),
                verbose=verbose,
            ),
        )
    results = tuner.fit()
    trials = []
    for result in results:
        metrics = dict(result.metrics or {})
        trials.append(
            {
                "params": {k: v for k, v in (result.config or {}).items() if k in sweep.space},
                "path": result.path,
                "error": None if result.error is None else f"{type(result.error).__name__}: {result.error}",
                **{k: metrics.get(k) for k in TRIAL_METRICS},
            }
        )
    trials.sort(key=lambda t: t["path"])
    write_summary(folder, trials, settings)
    return trials


def _settings(cfg: TrainConfig, given: Mapping[str, Any]) -> dict[str, Any]:
    """The stored settings of a new sweep (``sweep.json``), validated, with the defaults filled in."""
    search = given["search"] or ("random" if cfg.sweep is not None else "none")
    samples = given["samples"]
    if samples is not None and search != "random":
        raise ConfigError(f"--samples {samples}: draws apply to --search random, not --search {search}")
    if search == "random":
        samples = samples if samples is not None else int(cfg.sweep["num_samples"] if cfg.sweep else 1)
    out = {
        "config_path": str(cfg.path),
        "config": yaml.safe_load(cfg.path.read_text()),
        "seeds": 5 if given["seeds"] is None else given["seeds"],
        "search": search,
        "samples": 1 if samples is None else samples,
        "search_seed": 0 if given["search_seed"] is None else given["search_seed"],
        "timesteps": int(cfg.hyperparams["n_timesteps"]) if given["timesteps"] is None else given["timesteps"],
        "eval_episodes": 100 if given["eval_episodes"] is None else given["eval_episodes"],
    }
    for key in ("samples", "timesteps", "eval_episodes"):
        value = out[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"invalid --{key.replace('_', '-')}: a positive integer, got {value!r}")
    if isinstance(out["search_seed"], bool) or not isinstance(out["search_seed"], int):
        raise ConfigError(f"invalid --search-seed: an integer, got {out['search_seed']!r}")
    param_space(cfg, search, out["seeds"])  # validates the seeds and the search
    return out


# --- The summary ---------------------------------------------------------------------------------------------

#: The metrics of a trial (its last report: the dev evaluation).
TRIAL_METRICS = (
    "num_timesteps",
    "total_timesteps",
    "eval_episodes",
    "agent_trace_p",
    "agent_trace_p_ci_low",
    "agent_trace_p_ci_high",
    f"{REFERENCE}_trace_p",
    "diff_trace_p",
    "diff_trace_p_ci_low",
    "diff_trace_p_ci_high",
    "win_fraction",
)


def _point(params: Mapping[str, Any]) -> str:
    """A search point's label: its values other than the seed (floats to 6 significant digits)."""
    items = [f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items() if k != SEED_KEY]
    return ", ".join(items) or "(config)"


def summarize(trials: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per search point (in first-seen order): the evaluated training seeds, and the mean and 95 %
    bootstrap CI over them of the agent's dev tr P and of its paired difference to greedy_tot."""
    from baselines.stats import mean_ci

    groups: dict[str, list[Mapping[str, Any]]] = {}
    for t in trials:
        groups.setdefault(_point(t["params"]), []).append(t)
    rows = []
    for point, members in groups.items():
        done = [t for t in members if t["error"] is None and t["agent_trace_p"] is not None]
        row: dict[str, Any] = {"point": point, "n_seeds": len(done), "n_trials": len(members)}
        row["seeds"] = " ".join(str(t["params"][SEED_KEY]) for t in done)
        for key in ("agent_trace_p", f"{REFERENCE}_trace_p", "diff_trace_p"):
            est = mean_ci([float(t[key]) for t in done])
            row[key], row[f"{key}_ci_low"], row[f"{key}_ci_high"] = est.mean, est.low, est.high
        rows.append(row)
    return rows


def _cell(row: Mapping[str, Any], key: str) -> str:
    if not math.isfinite(row[key]):
        return "-"
    return f"{row[key]:.4g} [{row[key + '_ci_low']:.4g}, {row[key + '_ci_high']:.4g}]"


def format_markdown(rows: Sequence[Mapping[str, Any]], settings: Mapping[str, Any]) -> str:
    """The summary as a Markdown table."""
    lines = [
        f"Sweep of `{settings['config_path']}`: {settings['search']} search, {settings['timesteps']} steps per trial, "
        f"evaluation on the first {settings['eval_episodes']} seeds of the {DEV} split. Mean [95 % bootstrap CI] over "
        "the training seeds of the per-trial means; the paired difference is agent - greedy_tot (negative: better).",
        "",
        f"| search point | seeds | agent tr P [m^2] | {REFERENCE} tr P [m^2] | paired difference [m^2] |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        seeds = f"{r['n_seeds']}" + (f" of {r['n_trials']}" if r["n_seeds"] != r["n_trials"] else "")
        lines.append(
            f"| {r['point']} | {seeds} | {_cell(r, 'agent_trace_p')} | {_cell(r, f'{REFERENCE}_trace_p')} | "
            f"{_cell(r, 'diff_trace_p')} |"
        )
    return "\n".join(lines) + "\n"


def write_summary(folder: Path, trials: Sequence[Mapping[str, Any]], settings: Mapping[str, Any]) -> list[Path]:
    """``trials.csv``, ``summary.csv``, ``summary.md`` and ``sweep.png`` in ``folder`` (each atomically)."""
    from baselines.results import write_csv, write_figure

    keys = sorted({k for t in trials for k in t["params"]}, key=lambda k: (k != SEED_KEY, k))
    header = ["point", *keys, *TRIAL_METRICS, "error", "path"]
    rows = [{"point": _point(t["params"]), **t["params"], **t} for t in trials]
    summary = summarize(trials)
    written = [write_csv(folder / "trials.csv", header, rows)]
    if summary:
        written.append(write_csv(folder / "summary.csv", list(summary[0]), summary))
    text = format_markdown(summary, settings)
    write_text(folder / "summary.md", text)
    written.append(folder / "summary.md")
    written.append(write_figure(folder / "sweep.png", _plot(trials, summary)))
    print(text, end="")
    return written


def _plot(trials: Sequence[Mapping[str, Any]], summary: Sequence[Mapping[str, Any]]) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(5.0, 1.2 * len(summary) + 2.0), 6.5))
    axes = fig.subplots(2, 1, sharex=True)
    for i, row in enumerate(summary):
        done = [t for t in trials if _point(t["params"]) == row["point"] and t["agent_trace_p"] is not None]
        for ax, key in zip(axes, ("agent_trace_p", "diff_trace_p"), strict=True):
            ax.scatter(
                [i] * len(done),
                [t[key] for t in done],
                color="C0",
                s=18,
                zorder=3,
                label="training seeds" if i == 0 else None,
            )
            if done:
                low, high = row[f"{key}_ci_low"], row[f"{key}_ci_high"]
                ax.errorbar(
                    [i + 0.15],
                    [row[key]],
                    yerr=[[row[key] - low], [high - row[key]]],
                    fmt="s",
                    color="C1",
                    capsize=4,
                    label="mean, 95 % CI" if i == 0 else None,
                )
        axes[0].hlines(
            row[f"{REFERENCE}_trace_p"],
            i - 0.3,
            i + 0.3,
            color="C3",
            linestyles="--",
            label=REFERENCE if i == 0 else None,
        )
    axes[1].axhline(0.0, color="C3", linestyle="--", linewidth=1)
    axes[0].set_ylabel("dev tr P [m^2]")
    axes[1].set_ylabel(f"agent - {REFERENCE} [m^2]")
    axes[1].set_xticks(range(len(summary)), [r["point"] for r in summary], rotation=20, ha="right", fontsize=8)
    axes[0].legend(fontsize=8)
    axes[0].set_title("Sweep: dev tr P per training seed and search point")
    return fig


# --- The CLI -------------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.sweep", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, help="RL-Zoo YAML config with a sweep section")
    parser.add_argument("--seeds", type=int, default=None, help="training seeds per search point (default 5)")
    parser.add_argument(
        "--search",
        choices=SEARCHES,
        default=None,
        help="random: draw --samples points; grid: every choice combination; none: the config only "
        "(default: random with a sweep section, else none)",
    )
    parser.add_argument("--samples", type=int, default=None, help="random draws (default sweep.num_samples)")
    parser.add_argument("--search-seed", type=int, default=None, help="seed of the random draws (default 0)")
    parser.add_argument("--timesteps", type=int, default=None, help="steps per trial (default n_timesteps)")
    parser.add_argument("--eval-episodes", type=int, default=None, help="dev episodes per trial (default 100)")
    parser.add_argument("--storage", default="runs/sweep", help="folder of sweeps (shared by every node of a cluster)")
    parser.add_argument("--name", default=None, help="sweep name, the folder STORAGE/NAME (default: config stem)")
    parser.add_argument("--resume", action="store_true", help="restore a killed sweep and finish its trials")
    parser.add_argument("--address", default=None, help="ray.init address (default: a local instance)")
    parser.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs each trial reserves (default 1)")
    parser.add_argument("--max-concurrent", type=int, default=0, help="trials at once (default 0: as CPUs allow)")
    args = parser.parse_args(argv)
    try:
        sweep = plan_sweep(
            args.config,
            seeds=args.seeds,
            search=args.search,
            samples=args.samples,
            search_seed=args.search_seed,
            timesteps=args.timesteps,
            eval_episodes=args.eval_episodes,
            storage=args.storage,
            name=args.name,
            resume=args.resume,
            cpus_per_trial=args.cpus_per_trial,
            max_concurrent=args.max_concurrent,
        )
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    import ray

    from baselines.backends import check_reachable

    started = not ray.is_initialized()
    if started:
        try:
            if args.address is not None:
                check_reachable(args.address)
            ray.init(address=args.address)
        except (ValueError, ConnectionError) as e:
            print(f"error: --address: {e}", file=sys.stderr)
            return 2
    try:
        trials = run_sweep(sweep)
    finally:
        if started:
            ray.shutdown()
    failed = [t for t in trials if t["error"] is not None]
    for t in failed:
        print(f"trial {t['path']} failed: {t['error']}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
