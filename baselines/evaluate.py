"""Paired evaluation of policies: runner + statistics + plots; ``python -m baselines.evaluate``.

Runs policies x scenarios x envs x N episodes, on the first N seeds of a named split of :mod:`baselines.seeds`
(``split="dev"``, the default, for every decision; ``"test"`` for final rows, with ``--record``) or on an ad-hoc
range inside dev (``seed0``), in parallel (``--backend local``: processes on this machine; ``--backend ray
[--address ADDR]``: Ray tasks, see :mod:`baselines.backends`). The summary has one row per (env, scenario,
policy): mean time-averaged tr P(t|t) [m^2], packet delivery ratio, information delivered [m^-2], final ANMSE
and episode return, each as mean [95 % percentile bootstrap CI over seeds]; the paired differences of tr P, the
final ANMSE and the return against a reference policy with their paired bootstrap CIs, relative half-widths and
win fractions; and rliable's IQM and probability of improvement of the headline metric with their stratified
bootstrap CIs (:mod:`baselines.stats`). The console table fits 100 columns; ``summary.csv`` has every column.

Example::

    python -m baselines.evaluate --env commaware/TargetTracking-v0 --scenario paper_tracking \\
        --policies greedy_tot,greedy_tgt,unaware,random,nonmyopic:horizon=8,beam_width=4 --episodes 100

Outputs (one results folder, ``runs/eval-<timestamp>`` unless ``--out``; every file written atomically):

| file | content |
|---|---|
| ``episodes.csv`` | one row per (env, scenario, policy, seed): the scalars of the episode |
| ``episodes.partial.csv`` | while running: the rows of the chunks finished so far (removed at the end) |
| ``summary.csv`` | the table, with CI bounds as columns |
| ``steps.csv`` | (``--save-steps``) one row per step of every episode: the traces and positions |
| ``config.json`` | the run's configuration and package versions |
| ``trace_p_<env>_<scenario>.png`` | tr P(t\\|t) against time per policy, mean and 95 % band (envs with a target) |
| ``anmse_<env>_<scenario>.png`` | ANMSE against time per policy, mean and 95 % band |
| ``trajectories_<env>_<scenario>.png`` | every policy's path on the first seed over the true SNR map |

Results depend only on the seeds: the worker count, the chunk size and the backend change nothing (each
episode is ``env.reset(seed=seed)``; see :mod:`baselines.runner`). Workers run one rayon thread each
(``RAYON_NUM_THREADS=1`` unless set; the results do not depend on it).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import math
import platform
import re
import sys
import textwrap
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines.backends import BACKENDS, Backend, LocalBackend, MissingExtraError, make_backend, run_jobs
from baselines.policies import PolicySpec, parse_policy, parse_value, resolve_agent, split_policy_list
from baselines.results import write_csv, write_figure, write_json
from baselines.runner import (
    Chunk,
    EpisodeRecord,
    ScenarioSpec,
    chunk_size_for,
    default_preset,
    plan_chunks,
    run_chunk,
    validate_env,
    validate_scenario,
)
from baselines.seeds import DEV, SPLITS, TEST, VALIDATION, check_seeds, get_split, seeds_from
from baselines.stats import (
    BOOTSTRAP_SEED,
    N_RESAMPLES,
    improvement_probability,
    iqm_ci,
    mean_ci,
    paired_difference,
)

__all__ = [
    "DEFAULT_ENVS",
    "DEFAULT_POLICIES",
    "METRICS",
    "ConfigError",
    "Evaluation",
    "ScenarioSpec",
    "agent_files",
    "evaluate",
    "evaluation_seeds",
    "format_table",
    "headline_metric",
    "main",
    "make_chunks",
    "run_chunks",
    "summarize",
    "write_record",
    "write_results",
]

DEFAULT_ENVS = ("commaware/TargetTracking-v0",)
DEFAULT_POLICIES = ("greedy_tot", "greedy_tgt", "unaware", "random", "nonmyopic")
DEFAULT_EPISODES = 20

#: Episode scalars summarised in the table: field -> (column title, unit).
METRICS: Mapping[str, tuple[str, str]] = {
    "mean_trace_p": ("tr P", "m^2"),
    "delivery_ratio": ("PDR", ""),
    "information": ("info", "m^-2"),
    "final_anmse": ("ANMSE", ""),
    "episode_return": ("return", ""),
}

#: The partial results file: rewritten (atomically) while chunks finish, at most every PARTIAL_EVERY_S seconds.
PARTIAL = "episodes.partial.csv"
PARTIAL_EVERY_S = 2.0


#: The paired differences against the reference: (metric, column of the difference, column of the win fraction,
#: lower is better). Each difference also has ``<column>_rel_halfwidth``: its CI's half-width over the reference's
#: mean (the protocol's precision target: at most 0.05 against the best baseline).
PAIRED = (
    ("mean_trace_p", "diff_trace_p", "win_fraction", True),
    ("final_anmse", "diff_final_anmse", "win_fraction_final_anmse", True),
    ("episode_return", "diff_return", "win_fraction_return", False),
)

#: rliable's robust statistics (``iqm_<name>``, ``p_better_<name>``, each with ``_ci_low``/``_ci_high``) of a
#: group's headline metric: tr P where the env has a target, the final ANMSE where it does not (channel
#: learning); the other metric's columns are NaN. (metric, name). Lower is better for both.
ROBUST = (("mean_trace_p", "trace_p"), ("final_anmse", "final_anmse"))


class ConfigError(ValueError):
    """A bad evaluation configuration (unknown env id, preset, scenario key, policy or option)."""


@dataclass
class Evaluation:
    """The result of :func:`evaluate`: every episode record (sorted), the summary rows, the config, the folder."""

    records: list[EpisodeRecord]
    summary: list[dict[str, Any]]
    config: dict[str, Any]
    out: Path | None = None

    def table(self) -> str:
        return format_table(self.summary)


def _as_scenario(s: str | ScenarioSpec | None, overrides: Mapping[str, Any]) -> ScenarioSpec:
    if isinstance(s, ScenarioSpec):
        return ScenarioSpec(s.preset, {**overrides, **s.overrides}, s.label)
    if s is None or isinstance(s, str):
        return ScenarioSpec(s, dict(overrides))
    raise ValueError(f"invalid scenario {s!r}: a preset name or a ScenarioSpec")


#: The chunk plan (the runner's): kept under this name for callers of ``baselines.evaluate``.
make_chunks = plan_chunks


def run_chunks(
    chunks: Sequence[Chunk],
    workers: int = 1,
    progress: bool = True,
    *,
    backend: Backend | None = None,
    partial: str | Path | None = None,
) -> list[EpisodeRecord]:
    """Runs ``chunks`` on ``backend`` (default: the local one with ``workers`` processes) with a tqdm bar over
    episodes; returns every record in the order of the chunks. ``partial``: a CSV of the episodes finished so far,
    rewritten atomically as chunks finish (at most every ``PARTIAL_EVERY_S`` s, and after the first chunk)."""
    backend = backend or LocalBackend(workers)
    results: list[EpisodeRecord] = []
    last = -math.inf

    def finished(_: int, records: list[EpisodeRecord]) -> None:
        nonlocal last
        results.extend(records)
        if partial is not None and time.monotonic() - last >= PARTIAL_EVERY_S:
            write_csv(partial, EPISODE_COLUMNS, _episode_rows(_ordered(chunks, results)))
            last = time.monotonic()

    units = [len(c.seeds) for c in chunks]
    parts = run_jobs(
        backend, run_chunk, chunks, units=units, desc="evaluate", unit="episode", progress=progress, on_result=finished
    )
    return [r for records in parts for r in records]


def _ordered(chunks: Sequence[Chunk], records: Iterable[EpisodeRecord]) -> list[EpisodeRecord]:
    """``records`` (of some of the chunks) in the order of the chunks, then seeds."""
    order = {}
    for c in chunks:
        for s in c.seeds:
            order.setdefault((c.env_id, c.label, c.spec.label, s), len(order))
    return sorted(records, key=lambda r: order[(r.env_id, r.scenario, r.policy, r.seed)])


#: The columns of episodes.csv (and of the partial file).
EPISODE_COLUMNS = ("env", "scenario", "policy", "seed", *EpisodeRecord.SCALARS)


def _episode_rows(records: Iterable[EpisodeRecord]) -> Iterable[list[Any]]:
    for r in records:
        yield [r.env_id, r.scenario, r.policy, r.seed] + [getattr(r, k) for k in EpisodeRecord.SCALARS]


def _groups(records: Sequence[EpisodeRecord]) -> dict[tuple[str, str], dict[str, list[EpisodeRecord]]]:
    """(env, scenario) -> policy -> records, in first-seen order."""
    out: dict[tuple[str, str], dict[str, list[EpisodeRecord]]] = {}
    for r in records:
        out.setdefault((r.env_id, r.scenario), {}).setdefault(r.policy, []).append(r)
    return out


def _paired(
    mine: Mapping[int, EpisodeRecord], ref: Mapping[int, EpisodeRecord], common: Sequence[int], metric: str
) -> tuple[np.ndarray, np.ndarray]:
    """``metric`` of the policy's and of the reference's episodes on the ``common`` seeds, aligned."""
    return (
        np.array([getattr(mine[s], metric) for s in common], dtype=np.float64),
        np.array([getattr(ref[s], metric) for s in common], dtype=np.float64),
    )


def headline_metric(records: Iterable[EpisodeRecord]) -> str:
    """The metric a group of records is judged by: ``mean_trace_p`` where the env has a target, else
    ``final_anmse`` (channel learning)."""
    return "mean_trace_p" if any(len(r.target) for r in records) else "final_anmse"


def summarize(
    records: Sequence[EpisodeRecord],
    reference: str | None = "greedy_tot",
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> list[dict[str, Any]]:
    """One row per (env, scenario, policy): each metric's mean and 95 % bootstrap CI; against ``reference`` (a
    policy label) the paired difference of tr P, of the final ANMSE and of the return (policy - reference, over
    common seeds) with its paired bootstrap CI, its relative half-width and the fraction of seeds on which the
    policy is better; and rliable's interquartile mean and P(policy better than reference), each with its
    stratified bootstrap CI, for the headline metric (:func:`headline_metric`). Seedable, reproducible."""
    rows = []
    for (env_id, scenario), by_policy in _groups(records).items():
        ref = {r.seed: r for r in by_policy.get(reference or "", [])}
        headline = headline_metric(r for recs in by_policy.values() for r in recs)
        for policy, recs in by_policy.items():
            row: dict[str, Any] = {"env": env_id, "scenario": scenario, "policy": policy, "n_episodes": len(recs)}
            for metric in METRICS:
                est = mean_ci([getattr(r, metric) for r in recs], n_resamples=n_resamples, seed=seed)
                row[metric], row[f"{metric}_ci_low"], row[f"{metric}_ci_high"] = est.mean, est.low, est.high
            mine = {r.seed: r for r in recs}
            common = sorted(set(ref) & set(mine))
            row["reference"] = reference if ref else ""
            row["n_paired"] = len(common)
            row["headline"] = headline

            for metric, diff_key, win_key, lower in PAIRED:
                diff, wins = (None, math.nan)
                if common:
                    diff, wins = paired_difference(
                        *_paired(mine, ref, common, metric), n_resamples=n_resamples, seed=seed, lower_is_better=lower
                    )
                row[diff_key], row[f"{diff_key}_ci_low"], row[f"{diff_key}_ci_high"] = (
                    (diff.mean, diff.low, diff.high) if diff is not None else (math.nan,) * 3
                )
                base = abs(float(np.mean(_paired(mine, ref, common, metric)[1]))) if common else math.nan
                row[f"{diff_key}_rel_halfwidth"] = (
                    (diff.high - diff.low) / 2.0 / base if diff is not None and base > 0 else math.nan
                )
                row[win_key] = wins
            for metric, name in ROBUST:
                nan3 = (math.nan,) * 3
                iqm, better = nan3, nan3
                if metric == headline:
                    est = iqm_ci([getattr(r, metric) for r in recs], n_resamples=n_resamples, seed=seed)
                    iqm = (est.mean, est.low, est.high)
                    if common:
                        pair = _paired(mine, ref, common, metric)
                        est = improvement_probability(*pair, n_resamples=n_resamples, seed=seed)
                        better = (est.mean, est.low, est.high)
                row[f"iqm_{name}"], row[f"iqm_{name}_ci_low"], row[f"iqm_{name}_ci_high"] = iqm
                row[f"p_better_{name}"], row[f"p_better_{name}_ci_low"], row[f"p_better_{name}_ci_high"] = better
            rows.append(row)
    return rows


def _ci(row: Mapping[str, Any], key: str, scale: float, decimals: int, signed: bool = False) -> str:
    value = row[key]
    if not np.isfinite(value):
        return "-"
    fmt = f"{{:{'+' if signed else ''}.{decimals}f}}"
    low, high = (fmt.format(row[f"{key}_ci_{end}"] * scale) for end in ("low", "high"))
    return f"{fmt.format(value * scale)} [{low}, {high}]"


#: Width of a policy label in the console table (longer ones are cut; summary.csv has them whole).
POLICY_WIDTH = 18


def format_table(summary: Sequence[Mapping[str, Any]]) -> str:
    """The summary as a text table of at most 100 columns: one block per (env, scenario), the headline metric
    (tr P, or the final ANMSE without a target) with its CI, rliable's IQM and P(better), the packet delivery
    ratio, the return and the paired difference to the reference, then a legend. summary.csv has every column."""
    blocks: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for r in summary:
        blocks.setdefault((str(r["env"]), str(r["scenario"])), []).append(r)
    out = []
    for (env_id, scenario), rows in blocks.items():
        headline = str(rows[0].get("headline", "mean_trace_p"))
        reference = next((r["reference"] for r in rows if r["reference"]), "")
        n = max(int(r["n_episodes"]) for r in rows)
        top = max((abs(float(r[headline])) for r in rows if np.isfinite(r[headline])), default=1.0)
        if headline == "mean_trace_p":
            scale, title, name, diff_key = 1.0, "tr P [m^2]", "trace_p", "diff_trace_p"
        else:
            exponent = int(np.floor(np.log10(top))) if top > 0 else 0
            scale, title, name, diff_key = 10.0**-exponent, f"ANMSE [1e{exponent}]", "final_anmse", "diff_final_anmse"
            top *= scale
        # Three significant digits of the largest mean of the block (0.123, 1.03, 12.3).
        decimals = int(max(0, 2 - np.floor(np.log10(top)))) if top > 0 else 2
        header = ["policy", title, "IQM", "PDR", "return", f"d {title.split(' [')[0]} vs ref", "P(better)"]
        lines = []
        for r in rows:
            label = str(r["policy"])
            label = label if len(label) <= POLICY_WIDTH else label[: POLICY_WIDTH - 1] + "~"
            is_ref = r["policy"] == r["reference"]
            p_better = r.get(f"p_better_{name}", math.nan)
            iqm = r.get(f"iqm_{name}", math.nan) * scale
            lines.append(
                [
                    label,
                    _ci(r, headline, scale, decimals),
                    f"{iqm:.{decimals}f}" if np.isfinite(iqm) else "-",
                    f"{r['delivery_ratio']:.0%}" if np.isfinite(r["delivery_ratio"]) else "-",
                    f"{r['episode_return']:.4g}" if np.isfinite(r["episode_return"]) else "-",
                    "(reference)" if is_ref else _ci(r, diff_key, scale, decimals, signed=True),
                    ""
                    if is_ref or not np.isfinite(p_better)
                    else f"{p_better:.2f} [{r[f'p_better_{name}_ci_low']:.2f}, {r[f'p_better_{name}_ci_high']:.2f}]",
                ]
            )
        widths = [max(len(h), *(len(line[i]) for line in lines)) for i, h in enumerate(header)]
        fmt = "  ".join(f"{{:<{w}}}" if i == 0 else f"{{:>{w}}}" for i, w in enumerate(widths))
        out.append(f"{env_id.split('/')[-1]}, {scenario}: {n} seeds, paired against {reference or '-'}")
        out += [fmt.format(*header).rstrip(), "  ".join("-" * w for w in widths)]
        out += [fmt.format(*line).rstrip() for line in lines]
        out.append("")
    legend = (
        "Columns: the headline metric (tr P: time-averaged tr P(t|t) at the base station [m^2]; without a target "
        "the final ANMSE, in units of 10^E for [1eE]; lower is better) as mean [95 % bootstrap CI over seeds]; "
        "IQM: its interquartile mean (rliable); PDR: packet delivery ratio; return: mean episode return of the "
        "env's reward; d ... vs ref: paired difference policy - reference [95 % CI] (negative: better); "
        "P(better): rliable's probability that an episode of the policy beats one of the reference [95 % CI]. "
        "summary.csv has every metric with its CI, the information delivered, the win fractions and the CIs' "
        "relative half-widths."
    )
    return "\n".join(out + textwrap.wrap(legend, 100))


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_")


def write_results(
    out: str | Path,
    records: Sequence[EpisodeRecord],
    summary: Sequence[Mapping[str, Any]],
    config: Mapping[str, Any],
    *,
    plots: bool = True,
    save_steps: bool = False,
    trajectory_seed: int | None = None,
    n_resamples: int = N_RESAMPLES,
    bootstrap_seed: int = BOOTSTRAP_SEED,
) -> list[Path]:
    """Writes the results folder (see the module docs); returns the files written."""
    out = Path(out)
    written = [write_json(out / "config.json", dict(config))]
    ids = ["env", "scenario", "policy", "seed"]
    written.append(write_csv(out / "episodes.csv", EPISODE_COLUMNS, _episode_rows(records)))
    if summary:
        written.append(write_csv(out / "summary.csv", list(summary[0]), summary))
    if save_steps:
        traces = list(EpisodeRecord.TRACES)
        header = [*ids, "t", *traces, "robot_x", "robot_y", "target_x", "target_y"]

        def steps() -> Iterable[list[Any]]:
            for r in records:
                for t in range(r.n_steps):
                    target = list(r.target[t + 1]) if len(r.target) else ["", ""]
                    values = [bool(r.received[t]) if k == "received" else float(getattr(r, k)[t]) for k in traces]
                    yield [r.env_id, r.scenario, r.policy, r.seed, t + 1, *values, *r.positions[t + 1], *target]

        written.append(write_csv(out / "steps.csv", header, steps()))
    if plots:
        written += _write_plots(out, records, trajectory_seed, n_resamples, bootstrap_seed)
    return written


def _write_plots(
    out: Path, records: Sequence[EpisodeRecord], seed: int | None, n_resamples: int, bootstrap_seed: int
) -> list[Path]:
    from baselines.plots import plot_series, plot_trajectories

    written = []
    for (env_id, scenario), by_policy in _groups(records).items():
        name = f"{_slug(env_id.split('/')[-1])}_{_slug(scenario)}"
        where = f"{env_id.split('/')[-1]}, {scenario}"
        has_target = any(len(r.target) for recs in by_policy.values() for r in recs)
        keys = ["trace_p", "anmse"] if has_target else ["anmse"]
        for key in keys:
            n = max(len(recs) for recs in by_policy.values())
            what = "tr P(t|t)" if key == "trace_p" else "ANMSE"
            fig = plot_series(
                by_policy,
                key,
                f"{where}: {what}, mean and 95 % bootstrap band over {n} seeds",
                n_resamples=n_resamples,
                seed=bootstrap_seed,
            )
            written.append(write_figure(out / f"{key}_{name}.png", fig))
        chosen = {}
        for policy, recs in by_policy.items():
            pick = [r for r in recs if (r.seed == seed if seed is not None else r.world is not None)]
            if pick:
                chosen[policy] = pick[0]
        if chosen and any(r.world is not None for r in chosen.values()):
            s = next(iter(chosen.values())).seed
            fig = plot_trajectories(chosen, f"{where}: paths on seed {s}")
            written.append(write_figure(out / f"trajectories_{name}.png", fig))
    return written


def _versions() -> dict[str, str]:
    import commaware
    import gymnasium

    return {
        "python": platform.python_version(),
        "commaware": commaware.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        # A torch agent's float32 kernels depend on the build and the CPU (the tests allow 1e-6 across machines).
        **(
            {
                "torch": sys.modules["torch"].__version__,
                "torch_cpu": sys.modules["torch"].backends.cpu.get_cpu_capability(),
            }
            if "torch" in sys.modules
            else {}
        ),
    }


def _validate(
    envs: Sequence[str] | str,
    scenarios: Sequence[str | ScenarioSpec | None] | str | None,
    policies: Sequence[str | Mapping[str, Any] | PolicySpec] | str,
    overrides: Mapping[str, Any] | None,
    episodes: int,
) -> tuple[list[str], list[ScenarioSpec], list[PolicySpec]]:
    env_ids = [e.strip() for e in envs.split(",")] if isinstance(envs, str) else list(envs)
    for env_id in env_ids:
        validate_env(env_id)
    if scenarios is None or isinstance(scenarios, str):
        scenarios = [None] if scenarios is None else [s.strip() for s in scenarios.split(",")]
    specs_sc = [_as_scenario(s, overrides or {}) for s in scenarios]
    for env_id in env_ids:
        for sc in specs_sc:
            validate_scenario(sc.preset or default_preset(env_id), sc.overrides)
    if isinstance(policies, str):
        policies = split_policy_list(policies)
    specs = [parse_policy(p) for p in policies]
    if not env_ids or not specs_sc or not specs:
        raise ValueError("nothing to evaluate: give at least one env, scenario and policy")
    labels = [s.label for s in specs]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    if duplicates:
        raise ValueError(f"duplicate policies: {', '.join(duplicates)}")
    for env_id in env_ids:
        for sc in specs_sc:
            for s in specs:
                resolve_agent(s, env_id, sc.preset or default_preset(env_id))
        sc_labels = [sc.label_for(env_id) for sc in specs_sc]
        if len(set(sc_labels)) != len(sc_labels):
            raise ValueError(f"duplicate scenarios for {env_id}: {sc_labels} (give ScenarioSpec labels)")
    if isinstance(episodes, bool) or int(episodes) != episodes or episodes < 1:
        raise ValueError(f"invalid episodes: a positive integer, got {episodes}")
    return env_ids, specs_sc, specs


def evaluation_seeds(split: str | None, seed0: int | None, episodes: int) -> tuple[str | None, list[int]]:
    """The split's name (``None`` for an ad-hoc ``seed0``) and the seeds of an evaluation.

    ``split`` takes the split's first ``episodes`` seeds; ``seed0`` takes ``seed0 ..`` and must stay inside the dev
    split (the test split is read only through ``split="test"``, the others belong to training); neither: dev.
    """
    if split is not None and seed0 is not None:
        raise ValueError(f"give split ({split!r}) or seed0 ({seed0}), not both")
    if seed0 is None:
        name = get_split(split or DEV.name).name
        return name, list(SPLITS[name].seeds(int(episodes)))
    if isinstance(seed0, bool) or not isinstance(seed0, int | np.integer):
        raise ValueError(f"invalid seed0: an integer, got {seed0!r}")
    seeds = list(seeds_from(int(seed0), int(episodes)))
    check_seeds("seed0", seeds, DEV)
    return None, seeds


def evaluate(
    envs: Sequence[str] | str = DEFAULT_ENVS,
    scenarios: Sequence[str | ScenarioSpec | None] | str | None = None,
    policies: Sequence[str | Mapping[str, Any] | PolicySpec] | str = DEFAULT_POLICIES,
    episodes: int = DEFAULT_EPISODES,
    seed0: int | None = None,
    workers: int | None = None,
    *,
    split: str | None = None,
    overrides: Mapping[str, Any] | None = None,
    chunk_size: int | None = None,
    out: str | Path | None = None,
    reference: str | None = "greedy_tot",
    progress: bool = True,
    plots: bool = True,
    save_steps: bool = False,
    n_resamples: int = N_RESAMPLES,
    bootstrap_seed: int = BOOTSTRAP_SEED,
    backend: str | Backend = "local",
    address: str | None = None,
) -> Evaluation:
    """Evaluates ``policies`` on ``envs`` x ``scenarios``, ``episodes`` paired seeds from ``seed0``.

    Args:
        envs: commaware env ids (a comma-separated string works too).
        scenarios: preset names or :class:`ScenarioSpec` s; ``None`` (or a ``None`` entry): each env's default.
        policies: policy specs (:mod:`baselines.policies`); labels must be distinct.
        episodes: episodes per (env, scenario, policy): the first ``episodes`` seeds of ``split``, or
            ``seed0 .. seed0 + episodes - 1``.
        seed0: first seed of an ad-hoc run (inside the dev split, :mod:`baselines.seeds`); not with ``split``.
        workers: jobs at once (``None``: the backend's: this machine's cores, or a cluster's CPUs); results do not
            depend on it.
        split: a seed split of :mod:`baselines.seeds` (``"dev"``, the default without ``seed0``, or ``"test"``:
            final rows only).
        overrides: scenario keys applied to every scenario (a ScenarioSpec's own overrides win).
        chunk_size: episodes per task (``None``: a few tasks per worker); results do not depend on it.
        out: results folder (``episodes.partial.csv`` in it while running); ``None`` writes nothing.
        reference: the policy label the paired tr P differences are taken against.
        progress: show a tqdm bar over episodes.
        plots: write the PNGs (with ``out``).
        save_steps: write ``steps.csv`` (with ``out``).
        n_resamples: the bootstrap's resamples.
        bootstrap_seed: the bootstrap's generator seed.
        backend: ``"local"`` or ``"ray"`` (:mod:`baselines.backends`; built here and closed at the end), or a
            :class:`~baselines.backends.Backend` (used as it is, left open); results do not depend on it.
        address: with ``backend="ray"``: ``"auto"`` or ``HOST:PORT`` of a running cluster; ``None`` starts a local
            Ray instance.

    Raises:
        ConfigError: (a ValueError) an unknown env id, preset, scenario key, policy or option (the message names
            it), or a bad count.
        FileNotFoundError: a missing ``sb3:`` checkpoint (the message names the path).
        MissingExtraError: (an ImportError) ``backend="ray"`` without the ray extra.
        ConnectionError: no Ray cluster at ``address``.
    """
    try:
        env_ids, specs_sc, specs = _validate(envs, scenarios, policies, overrides, episodes)
        split, seeds = evaluation_seeds(split, seed0, episodes)
        workers = None if workers is None else _positive_int("workers", workers)
        chunk_size = None if chunk_size is None else _positive_int("chunk_size", chunk_size)
        if isinstance(backend, Backend):
            if address is not None:
                raise ValueError("invalid address: give it with a backend name, not with a Backend instance")
            built = None
        else:
            backend = built = make_backend(backend, workers, address)  # closed at the end: this call built it
    except ValueError as e:
        raise ConfigError(str(e)) from e
    try:
        workers = backend.workers if workers is None else workers
        groups = len(env_ids) * len(specs_sc) * len(specs)
        if chunk_size is None:
            chunk_size = chunk_size_for(groups, len(seeds), workers)
        chunks = make_chunks(env_ids, specs_sc, specs, seeds, chunk_size, world_seeds=seeds[:1])
        started = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
        partial = None if out is None else Path(out) / PARTIAL
        records = run_chunks(chunks, progress=progress, backend=backend, partial=partial)
        summary = summarize(records, reference, n_resamples, bootstrap_seed)
        config = {
            "envs": env_ids,
            "scenarios": [
                {"label": [sc.label_for(e) for e in env_ids], "preset": sc.preset, "overrides": dict(sc.overrides)}
                for sc in specs_sc
            ],
            "policies": [{"label": s.label, "name": s.name, "options": dict(s.options)} for s in specs],
            "episodes": int(episodes),
            "split": split,
            "seed0": seeds[0],
            "backend": backend.name,
            "workers": workers,
            "chunk_size": chunk_size,
            "reference": reference,
            "n_resamples": n_resamples,
            "bootstrap_seed": bootstrap_seed,
            "started": started,
            "finished": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
            "versions": _versions(),
        }
        result = Evaluation(records, summary, config)
        if out is not None:
            result.out = Path(out)
            write_results(
                out,
                records,
                summary,
                config,
                plots=plots,
                save_steps=save_steps,
                trajectory_seed=seeds[0],
                n_resamples=n_resamples,
                bootstrap_seed=bootstrap_seed,
            )
            with contextlib.suppress(FileNotFoundError):
                partial.unlink()  # the final files are written
        return result
    finally:
        if built is not None:
            built.close()


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"invalid {name}: a positive integer, got {value}")
    return int(value)


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise ConfigError(f"invalid --set {item!r}: expected key=value")
        out[key.strip()] = parse_value(value)
    return out


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m baselines.evaluate",
        description="Paired evaluation of baseline and learned policies on commaware envs, on a named seed split "
        "(baselines.seeds: dev for every decision, test for final rows only).",
    )
    p.add_argument("--env", action="append", help=f"env id, repeatable or a comma list (default {DEFAULT_ENVS[0]})")
    p.add_argument("--scenario", action="append", help="preset name, repeatable or a comma list (default: the env's)")
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="scenario override for every scenario"
    )
    p.add_argument(
        "--policies",
        action="append",
        help=f"comma list of policy specs, repeatable (default {','.join(DEFAULT_POLICIES)}); "
        "options as nonmyopic:horizon=8,beam_width=4; sb3:[algo:]path.zip",
    )
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="episodes per policy and scenario")
    p.add_argument(
        "--split",
        choices=[VALIDATION.name, DEV.name, TEST.name],
        default=None,
        help=f"seed split: its first --episodes seeds (default {DEV}; {TEST}: final rows only, with --record; "
        f"{VALIDATION}: the seeds of train.ppo's validations)",
    )
    p.add_argument("--seed0", type=int, default=None, help="first seed of an ad-hoc run (inside the dev split)")
    p.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="PATH",
        help="also write the run's result file (command, commit, agents, summary, per-episode scalars), e.g. "
        "train/agents/<name>/test.json; an existing file is kept unless --overwrite",
    )
    p.add_argument("--overwrite", action="store_true", help="with --record: replace an existing result file")
    p.add_argument("--backend", choices=BACKENDS, default="local", help="local: processes here; ray: Ray tasks")
    p.add_argument(
        "--address",
        default=None,
        help="with --backend ray: 'auto' or HOST:PORT of a running cluster (default: a "
        "local Ray instance started for this run)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="jobs at once (default: os.cpu_count(), or the cluster's CPUs)"
    )
    p.add_argument("--chunk-size", type=int, default=None, help="episodes per task (default: a few tasks per worker)")
    p.add_argument("--out", type=Path, default=None, help="results folder (default runs/eval-<timestamp>)")
    p.add_argument("--reference", default="greedy_tot", help="policy the paired differences are taken against")
    p.add_argument("--resamples", type=int, default=N_RESAMPLES, help="bootstrap resamples")
    p.add_argument("--bootstrap-seed", type=int, default=BOOTSTRAP_SEED, help="seed of the bootstrap")
    p.add_argument("--save-steps", action="store_true", help="also write steps.csv (every step of every episode)")
    p.add_argument("--no-plots", action="store_true", help="write no PNGs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _comma_list(values: Sequence[str] | None) -> list[str] | None:
    if not values:
        return None
    return [v.strip() for value in values for v in value.split(",") if v.strip()]


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI; returns the exit status (2 for a bad configuration)."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.address is not None and args.backend != "ray":
        parser.error(f"--address needs --backend ray (got --backend {args.backend})")
    out = args.out or Path("runs") / f"eval-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    policies = (
        [spec for value in args.policies for spec in split_policy_list(value)] if args.policies else DEFAULT_POLICIES
    )
    if args.record is not None and args.record.exists() and not args.overwrite:
        print(
            f"{parser.prog}: error: --record: {args.record} exists (the test split is read once per agent; "
            "give --overwrite only for a changed agent)",
            file=sys.stderr,
        )
        return 2
    started = time.monotonic()
    try:
        result = evaluate(
            envs=_comma_list(args.env) or DEFAULT_ENVS,
            scenarios=_comma_list(args.scenario),
            policies=policies,
            episodes=args.episodes,
            seed0=args.seed0,
            split=args.split,
            workers=args.workers,
            overrides=_parse_set(args.set),
            chunk_size=args.chunk_size,
            out=out,
            reference=args.reference,
            progress=not args.quiet,
            plots=not args.no_plots,
            save_steps=args.save_steps,
            n_resamples=args.resamples,
            bootstrap_seed=args.bootstrap_seed,
            backend=args.backend,
            address=args.address,
        )
    except (ConfigError, FileNotFoundError, MissingExtraError, ConnectionError) as e:
        print(f"{parser.prog}: error: {e}", file=sys.stderr)
        return 2
    print(result.table())
    print(f"results in {out}")
    if args.record is not None:
        argv = list(sys.argv[1:] if argv is None else argv)
        write_record(args.record, result, argv, time.monotonic() - started)
        print(f"result file {args.record}")
    return 0


#: The per-episode scalars a result file keeps (enough to recompute every statistic of its summary).
RECORD_SCALARS = ("mean_trace_p", "final_anmse", "episode_return", "delivery_ratio")


def _git(*args: str) -> str:
    import subprocess

    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def agent_files(paths: Mapping[str, str | Path]) -> dict[str, dict[str, str]]:
    """policy label -> its checkpoint file's path (relative to the checkout), sha256 and the commit that last
    changed it."""
    import hashlib

    out = {}
    for key, path in paths.items():
        path = Path(path)
        if path.is_absolute() and path.is_relative_to(Path.cwd()):
            path = path.relative_to(Path.cwd())  # the checkout's path, the same on every machine
        digest = hashlib.sha256(path.read_bytes()).hexdigest() if path.is_file() else ""
        out[key] = {"path": str(path), "sha256": digest, "commit": _git("log", "-1", "--format=%H", "--", str(path))}
    return out


def _agents(config: Mapping[str, Any]) -> dict[str, dict[str, str]]:
    """policy label -> the checkpoint it loads (:func:`agent_files`)."""
    paths = {}
    for env_id in config["envs"]:
        for sc in config["scenarios"]:
            for pol in config["policies"]:
                spec = parse_policy({"name": pol["name"], **pol["options"], "label": pol["label"]})
                spec = resolve_agent(spec, env_id, sc["preset"] or default_preset(env_id))
                if spec.name != "sb3":
                    continue
                path = Path(str(spec.options["path"]))
                key = pol["label"] if pol["name"] != "agent" else f"{pol['label']} ({path.parent.name})"
                paths[key] = path
    return agent_files(paths)


def write_record(
    path: str | Path,
    result: Evaluation,
    argv: Sequence[str],
    wall_s: float,
    *,
    module: str = "baselines.evaluate",
    agents: Mapping[str, str | Path] | None = None,
) -> Path:
    """The result file of a run (a final row's provenance): the command that reproduces it (``python -m module
    argv``), the commit it ran at, the checkpoints it loaded (``agents``: label -> checkpoint file; default those
    of ``result.config``'s policies), its split and seeds, the summary and every episode's scalars."""
    import shlex

    episodes: dict[str, dict[str, dict[str, list[float]]]] = {}
    for r in result.records:
        per = episodes.setdefault(f"{r.env_id}|{r.scenario}", {}).setdefault(r.policy, {"seed": []})
        per["seed"].append(r.seed)
        for key in RECORD_SCALARS:
            per.setdefault(key, []).append(getattr(r, key))
    record = {
        "command": f"python -m {module} " + shlex.join(argv),
        "commit": _git("rev-parse", "HEAD"),
        "dirty": bool(_git("status", "--porcelain", "--untracked-files=no")),
        "agents": _agents(result.config) if agents is None else agent_files(agents),
        "split": result.config["split"],
        "episodes": result.config["episodes"],
        "seeds": [result.records[0].seed, max(r.seed for r in result.records)] if result.records else [],
        "reference": result.config["reference"],
        "wall_s": round(wall_s, 1),
        "workers": result.config["workers"],
        "versions": result.config["versions"],
        "summary": result.summary,
        "per_episode": episodes,
    }
    return write_json(path, record)


if __name__ == "__main__":
    sys.exit(main())
