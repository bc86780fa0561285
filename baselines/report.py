"""Markdown tables of the final rows from result files: ``python -m baselines.report [FILE ...]``.

A result file is what ``baselines.evaluate --split test --record FILE`` writes (``train/agents/<name>/test.json``,
made by ``make final-rows``); every number of the README's and the docs' final tables is printed by this module
from those files, never typed. Without arguments it reads every ``train/agents/*/test.json``.

Columns: the group's headline metric (tr P, or the final ANMSE without a target) as mean [95 % CI], rliable's IQM
[95 % CI], the packet delivery ratio, the mean return, the paired difference to the reference [95 % CI] with the
CI's half-width relative to the reference's mean, and P(better than the reference) [95 % CI].

``--scratch``: the PPO-from-scratch table of issue 19, one block per ``*_ppo`` agent's result file: its policies and
those of its preset's residual agent's file (``nonmyopic`` is only there; the planners are deterministic and the
seeds the same, so rows of the two files pair), each against the PPO agent on the same seeds.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from baselines.policies import parse_policy

__all__ = ["agents", "combined", "main", "markdown", "scratch"]

ROOT = Path(__file__).resolve().parents[1]


def _g(value: float, signed: bool = False) -> str:
    if not math.isfinite(value):
        return "-"
    text = f"{value:+#.3g}" if signed else f"{value:#.3g}"  # '#': trailing zeros kept (1.20, not 1.2)
    return text.rstrip(".").replace("e-0", "e-")


def _ci(row: Mapping[str, Any], key: str, signed: bool = False) -> str:
    if key.startswith("p_better"):  # a probability: two decimals
        return f"{row[key]:.2f} [{row[key + '_ci_low']:.2f}, {row[key + '_ci_high']:.2f}]"
    return f"{_g(row[key], signed)} [{_g(row[key + '_ci_low'], signed)}, {_g(row[key + '_ci_high'], signed)}]"


def markdown(record: Mapping[str, Any], caption: bool = True) -> str:
    """The final rows of one result file as a Markdown table (with its command, seeds and reference)."""
    summary = record["summary"]
    headline = summary[0]["headline"]
    name, diff = ("trace_p", "diff_trace_p") if headline == "mean_trace_p" else ("final_anmse", "diff_final_anmse")
    title = "tr P [m^2]" if headline == "mean_trace_p" else "final ANMSE"
    reference = record["reference"]
    lines = []
    if caption:
        first, last = record["seeds"]
        lines.append(
            f"{summary[0]['env']}, `{summary[0]['scenario']}`: {record['episodes']} paired seeds of the "
            f"{record['split']} split ({first}-{last}), reference `{reference}`; `{record['command']}`"
        )
        lines.append("")
    lines.append(
        f"| policy | mean {title} | IQM | PDR | return | {title.split(' [')[0]} - {reference} (CI half-width) "
        f"| P(better than {reference}) |"
    )
    lines.append("|---|---:|---:|---:|---:|---:|---:|")
    for r in summary:
        is_ref = r["policy"] == reference
        policy = r["policy"] if not r["policy"].startswith("sb3:") else f"sb3 ({Path(r['policy']).parent.name})"
        width = r[f"{diff}_rel_halfwidth"]
        lines.append(
            f"| {policy} | {_ci(r, headline)} | {_ci(r, f'iqm_{name}')} | {r['delivery_ratio']:.1%} | "
            f"{_ci(r, 'episode_return')} | "
            + ("(reference)" if is_ref else f"{_ci(r, diff, signed=True)} (±{width:.1%})")
            + " | "
            + ("" if is_ref else _ci(r, f"p_better_{name}"))
            + " |"
        )
    return "\n".join(lines).replace("%", " %").replace("(± ", "(±").replace("  %", " %")


def combined(records: Sequence[Mapping[str, Any]]) -> str:
    """One Markdown table over several result files of the same headline metric, a scenario column first (the
    README's headline table); the best mean of each scenario in bold."""
    first = records[0]["summary"][0]["headline"]
    name, diff = ("trace_p", "diff_trace_p") if first == "mean_trace_p" else ("final_anmse", "diff_final_anmse")
    title = "tr P [m^2]" if first == "mean_trace_p" else "final ANMSE"
    lines = [
        f"| scenario | policy | mean {title} | IQM | PDR | {title.split(' [')[0]} - reference (CI half-width) "
        "| P(better than reference) |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for record in records:
        summary = record["summary"]
        if summary[0]["headline"] != first:
            raise ValueError(f"{record['command']}: headline {summary[0]['headline']}, not {first}")
        best = min(r[first] for r in summary)
        for r in summary:
            is_ref = r["policy"] == record["reference"]
            mean = _ci(r, first)
            mean, policy = (f"**{mean}**", f"**{r['policy']}**") if r[first] == best else (mean, r["policy"])
            width = r[f"{diff}_rel_halfwidth"]
            lines.append(
                f"| {r['scenario']} | {policy} | {mean} | {_g(r[f'iqm_{name}'])} | {r['delivery_ratio']:.1%} | "
                + ("(reference)" if is_ref else f"{_ci(r, diff, signed=True)} (±{width:.1%})")
                + " | "
                + ("" if is_ref else _ci(r, f"p_better_{name}"))
                + " |"
            )
    return "\n".join(lines).replace("%", " %").replace("  %", " %")


def agents(records: Sequence[Mapping[str, Any]]) -> str:
    """One row per committed agent: its training (steps, wall time, from the agent folder) and its final row
    against the reference of its result file (the best baseline)."""
    lines = [
        "| agent | trained | seeds | metric | agent | reference | agent - reference (CI half-width) | IQM agent / "
        "reference | P(agent better) |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    for record in records:
        rows = {r["policy"]: r for r in record["summary"]}
        # The agent's row: ``agent``, or an ``agent:variant=V`` of the agent's variant.
        agent = next((row for policy, row in rows.items() if policy.split(":")[0] == "agent"), None)
        ref = rows[record["reference"]]
        # Or a learned leaf value of the beam search (``nonmyopic:value=train/agents/<folder>``, train.exit).
        valued = next((row for policy, row in rows.items() if policy.startswith("nonmyopic:value=")), None)
        if agent is None and valued is None:
            continue
        if agent is None:
            agent = valued
            folder = Path(str(parse_policy(agent["policy"]).options["value"]))
        else:
            folder = Path(next(v["path"] for k, v in record["agents"].items() if k.startswith("agent"))).parent
        trained, here = "-", ROOT / "train" / "agents" / folder.name
        if (here / "value.json").is_file():
            made_by = json.loads((here / "value.json").read_text())["made_by"]
            wall = sum(row.get("seconds", 0.0) for row in made_by.get("history", []))
            trained = f"train.exit, {len(made_by.get('history', []))} iterations (run: {wall / 60:.0f} min)"
        elif (here / "agent.json").is_file() and (here / "train_summary.json").is_file():
            steps = json.loads((here / "agent.json").read_text())["num_timesteps"]
            run = json.loads((here / "train_summary.json").read_text())
            wall = run.get("wall_s", run.get("wall_s_to_this_checkpoint", math.nan))
            trained = f"{int(steps):,} steps (run: {wall / 60:.0f} min)"
        headline = agent["headline"]
        name, diff = ("trace_p", "diff_trace_p") if headline == "mean_trace_p" else ("final_anmse", "diff_final_anmse")
        metric = "tr P [m^2]" if headline == "mean_trace_p" else "final ANMSE"
        lines.append(
            f"| `{folder.name}` | {trained} | {record['episodes']} | {metric} | {_ci(agent, headline)} | "
            f"{record['reference']} {_ci(ref, headline)} | {_ci(agent, diff, signed=True)} "
            f"(±{agent[f'{diff}_rel_halfwidth']:.1%}) | {_g(agent[f'iqm_{name}'])} / {_g(ref[f'iqm_{name}'])} | "
            f"{_ci(agent, f'p_better_{name}')} |"
        )
    return "\n".join(lines).replace("%", " %").replace("  %", " %")


#: The baselines of the PPO-from-scratch table, in its order (those a result file has).
SCRATCH_POLICIES = ("random", "unaware", "greedy_tgt", "greedy_tot", "greedy_chnl", "nonmyopic")


def _trained(folder: str) -> str:
    """Steps and the run's CPU (else wall) minutes of a committed agent, from its agent.json and
    train_summary.json (``cpu_s``: the training process's CPU time, validations included)."""
    here = ROOT / "train" / "agents" / folder
    if not ((here / "agent.json").is_file() and (here / "train_summary.json").is_file()):
        return "-"
    steps = int(json.loads((here / "agent.json").read_text())["num_timesteps"])
    run = json.loads((here / "train_summary.json").read_text())
    ran = int(run.get("num_timesteps", steps))
    text = f"{steps:,} steps" if ran == steps else f"{steps:,} steps, the validation-best of a {ran:,}-step run"
    if "cpu_s" in run:
        return f"{text}; run: {run['cpu_s'] / 60:.1f} CPU-min"
    wall = run.get("wall_s", run.get("wall_s_to_this_checkpoint", math.nan))
    return f"{text}; run: {wall / 60:.1f} min wall, 1 thread"


def scratch(records: Sequence[Mapping[str, Any]], companions: Mapping[int, Mapping[str, Any]]) -> str:
    """The PPO-from-scratch table: per ``_ppo`` record (``records``), the baselines of :data:`SCRATCH_POLICIES`
    from it and from ``companions[i]`` (the residual agent's record of the same env, preset and seeds, or absent),
    and the agent. Each baseline row has the paired difference PPO - baseline [95 % CI] of the headline metric and
    of the return (the sum of the env's default reward: the goal's metric on CommAware-v0 only), and the fraction
    of seeds on which PPO's metric is strictly lower. The commands of the files follow the table, numbered in its
    ``file`` column."""
    from baselines.stats import mean_ci, paired_difference

    lines = [
        "| id, preset | policy | file | metric | mean [95 % CI] | IQM | return | PPO - policy, metric "
        "| PPO better (seeds) | PPO - policy, return |",
        "|---|---|---:|---|---:|---:|---:|---:|---:|---:|",
    ]
    commands: list[str] = []

    def number(record: Mapping[str, Any]) -> int:
        if record["command"] not in commands:
            commands.append(record["command"])
        return commands.index(record["command"]) + 1

    for i, record in enumerate(records):
        key, per = next(iter(record["per_episode"].items()))
        agent = next(r for r in record["summary"] if r["policy"].split(":")[0] == "agent")
        headline = agent["headline"]
        name = "trace_p" if headline == "mean_trace_p" else "final_anmse"
        metric = "tr P [m^2]" if headline == "mean_trace_p" else "final ANMSE"
        mine = per[agent["policy"]]
        sources = [(record, r) for r in record["summary"]]
        other = companions.get(i)
        if other is not None:
            theirs = other["per_episode"][key]
            if next(iter(theirs.values()))["seed"] != mine["seed"]:
                raise ValueError(f"{other['command']}: not the seeds of {record['command']}")
            have = {r["policy"] for r in record["summary"]}
            sources += [(other, r) for r in other["summary"] if r["policy"] not in have]
        rows = {r["policy"]: (src, r) for src, r in sources}
        env, scenario = key.split("|")
        label = f"{env.split('/')[-1]}, `{scenario}`"
        folder = Path(next(v["path"] for k, v in record["agents"].items() if k.startswith("agent"))).parent.name
        for policy in [p for p in SCRATCH_POLICIES if p in rows] + [agent["policy"]]:
            src, row = rows[policy]
            values = src["per_episode"][key][policy]
            cells = [label, f"`{policy}`", str(number(src)), metric, _ci(row, headline), _g(row[f"iqm_{name}"])]
            ret = mean_ci(values["episode_return"])
            cells.append(f"{_g(ret.mean)} [{_g(ret.low)}, {_g(ret.high)}]")
            if policy == agent["policy"]:
                cells[1] = f"**PPO from scratch** (`{folder}`: {_trained(folder)})"
                cells += ["", "", ""]
            else:
                diff, wins = paired_difference(mine[headline], values[headline])
                ret, _ = paired_difference(mine["episode_return"], values["episode_return"], lower_is_better=False)
                cells += [
                    f"{_g(diff.mean, True)} [{_g(diff.low, True)}, {_g(diff.high, True)}]",
                    f"{wins:.0%}",
                    f"{_g(ret.mean, True)} [{_g(ret.low, True)}, {_g(ret.high, True)}]",
                ]
            lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines += [f"{n}. `{command}`" for n, command in enumerate(commands, 1)]
    return "\n".join(lines).replace("%", " %").replace("  %", " %")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m baselines.report", description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="*", type=Path, help="result files (default: train/agents/*/test.json)")
    parser.add_argument("--combined", action="store_true", help="one table over the files (a scenario column)")
    parser.add_argument("--agents", action="store_true", help="one row per committed agent against its reference")
    parser.add_argument("--scratch", action="store_true", help="the PPO-from-scratch table (the *_ppo agents' files)")
    args = parser.parse_args(argv)
    if args.scratch:
        ppo = args.files or sorted((ROOT / "train" / "agents").glob("*_ppo/test.json"))
        records = [json.loads(Path(path).read_text()) for path in ppo]
        companions = {}
        for i, path in enumerate(ppo):
            residual = Path(path).parent.with_name(Path(path).parent.name.removesuffix("_ppo")) / "test.json"
            if residual.is_file():
                companions[i] = json.loads(residual.read_text())
        print(scratch(records, companions))
        return 0
    files = args.files or sorted((ROOT / "train" / "agents").glob("*/test.json"))
    if not files:
        print(f"{parser.prog}: error: no result files", file=sys.stderr)
        return 2
    records = [json.loads(Path(path).read_text()) for path in files]
    if args.combined or args.agents:
        print(combined(records) if args.combined else agents(records))
        return 0
    for record in records:
        print(markdown(record))
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
