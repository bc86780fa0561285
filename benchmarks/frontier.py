"""The planners' frontier (issue 18): the beam search's metric against its decision time over a grid of H and B.

``python -m benchmarks.frontier [--presets ...] [--horizons 6,12,24] [--beams 4,16,64,256,1024] [--budget-s S]
[--resume] [--clairvoyant 12x16 [--clairvoyant-seeds N] [--clairvoyant-only]]``

Each point (env, preset, H, B) is the ``nonmyopic:horizon=H,beam_width=B`` policy of :mod:`baselines.policies`
(the env's objective: ``tgt``, ``tot``, ``chnl``) on the first N seeds of the ``dev`` split
(:mod:`baselines.seeds`), one process, one thread. Its decision time is the median wall time of the policy's
``predict`` (one ``planner_action`` call, the Python call included) over every step of its episodes, measured in
this run; its metric the env's headline (mean tr P [m^2] for TargetTracking-v0, the return for CommAware-v0, the
final ANMSE for ChannelLearning-v0) with its bootstrap CI (:func:`baselines.stats.mean_ci`) and the paired
difference to H 12, B 16 (the ``nonmyopic`` default) on their common seeds.

Seeds per point: one pilot episode per point first; each point then gets the seeds that its estimated episode
time (the fit of log pilot time on log H and log B over the case's points: one pilot is noisy on a shared
machine) fits into an equal share of ``--budget-s``, between ``--min-seeds`` and ``--max-seeds``, so the
expensive points have fewer seeds and wider CIs (the table states N and the CI). The reference H 12, B 16 gets
at least the seeds of its case's largest point (up to 100) and runs first, so that the pairs cover every point;
then the points run from the cheapest up. Every episode is appended to the point's checkpoint
(``<out>/points/*.json``), so ``--resume`` continues where a run stopped, and ``--deadline HH:MM`` (UTC) stops
starting episodes after that time. The table (``<out>.md``) and one figure per env
(``figures/frontier_<env>.png``) are rewritten after every point. Last, ``time_states`` times every point at
the same states (one episode, interleaved), the decision time to compare points by; ``--timing-only`` runs it
alone. The seeds per point depend on the pilots'
timings, so a rerun reproduces each point's numbers for its N (the table's), not the N itself.

The clairvoyant reference (``--clairvoyant 12x16,12x64``, also alone with ``--clairvoyant-only``): the same search
given the truth (``clairvoyant:horizon=H,beam_width=B`` of :mod:`baselines.policies`: P(connected) = 1{true SNR >=
T} per truth cell and the target's true path), on the first ``--clairvoyant-seeds`` seeds of the reference's, a
row of each table (paired with the reference) and a dashed line of each figure. An analysis tool that reads the
truth, not a policy; not a bound either (``planning::plan_horizon_clairvoyant``: with a 0/1 P(connected) a robot
far from every connected cell sees J_tgt = 0 on every path, and the beam is blind). With ``chnl``
(ChannelLearning-v0) it is the planner bit for bit (kriging variances do not depend on the values).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.results import write_figure, write_json, write_text
from baselines.seeds import DEV
from baselines.stats import mean_ci, paired_difference

ROOT = Path(__file__).resolve().parent
#: (env id, preset, metric field of EpisodeRecord, label, lower is better)
CASES: dict[str, tuple[str, str, str, str, bool]] = {
    "paper_tracking": ("commaware/TargetTracking-v0", "paper_tracking", "mean_trace_p", "mean tr P [m^2]", True),
    "tracking_wall": ("commaware/TargetTracking-v0", "tracking_wall", "mean_trace_p", "mean tr P [m^2]", True),
    "tracking_orbit": ("commaware/TargetTracking-v0", "tracking_orbit", "mean_trace_p", "mean tr P [m^2]", True),
    "comm_aware": ("commaware/CommAware-v0", "paper_tracking", "episode_return", "return", False),
    "channel_learning": ("commaware/ChannelLearning-v0", "paper_learning", "final_anmse", "final ANMSE", True),
}
#: The reference point of the paired differences: the ``nonmyopic`` defaults.
REFERENCE = (12, 16)


class TimedPolicy:
    """A policy whose ``predict`` calls are timed (wall clock, seconds) into ``times``."""

    def __init__(self, policy: Any):
        self.policy = policy
        self.label = policy.label
        self.times: list[float] = []

    def reset(self, seed: int) -> None:
        self.policy.reset(seed)

    def predict(self, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        out = self.policy.predict(*args, **kwargs)
        self.times.append(time.perf_counter() - t0)
        return out


def point_path(out: Path, case: str, h: int, b: int, kind: str = "nonmyopic") -> Path:
    """A point's checkpoint; ``kind`` ``clairvoyant``: the clairvoyant reference at that H and B."""
    suffix = "" if kind == "nonmyopic" else f"_{kind}"
    return out / "points" / f"{case}_H{h}_B{b}{suffix}.json"


def load_point(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text()) if path.exists() else {"episodes": []}


def run_episodes(
    case: str, h: int, b: int, seeds: Sequence[int], path: Path, deadline: float | None, kind: str = "nonmyopic"
) -> None:
    """Runs the point's episodes on ``seeds`` not in its checkpoint, appending each to it (``kind``: the policy
    name, ``nonmyopic`` or ``clairvoyant``)."""
    from baselines.policies import make_policy
    from baselines.runner import make_env, run_episode

    env_id, preset, field, _, _ = CASES[case]
    point = load_point(path)
    done = {e["seed"] for e in point["episodes"]}
    todo = [s for s in seeds if s not in done]
    if not todo:
        return
    env = make_env(env_id, preset)
    try:
        policy = TimedPolicy(make_policy(f"{kind}:horizon={h},beam_width={b}", env))
        for seed in todo:
            if deadline is not None and time.time() > deadline:
                break
            policy.times.clear()
            t0 = time.perf_counter()
            rec = run_episode(env, policy, seed, env_id=env_id, scenario=preset)
            point["episodes"].append(
                {
                    "seed": seed,
                    "metric": float(getattr(rec, field)),
                    "wall_s": time.perf_counter() - t0,
                    "decision_ms": [round(1e3 * t, 3) for t in policy.times],
                }
            )
            point.update(case=case, env_id=env_id, preset=preset, horizon=h, beam_width=b, metric=field, policy=kind)
            write_text(path, json.dumps(point, separators=(",", ":")) + "\n")  # compact: ~1 kB per episode
    finally:
        env.close()


def time_states(out: Path, case: str, grid: Sequence[tuple[int, int]], every: int = 10) -> None:
    """Decision times of every grid point at the same states: one episode (the first dev seed) driven by the
    reference planner, and at every ``every``-th step one decision of each (H, B) in turn (the order rotating),
    so that the points' times share states and machine load; ms per decision into ``<out>/timing_<case>.json``."""
    from baselines.runner import make_env

    env_id, preset, _, _, _ = CASES[case]
    env = make_env(env_id, preset)
    sim = env.unwrapped
    objective = {"commaware/TargetTracking-v0": "tgt", "commaware/CommAware-v0": "tot"}.get(env_id, "chnl")
    times: dict[str, list[float]] = {f"H{h}_B{b}": [] for h, b in grid}
    try:
        env.reset(seed=DEV.start)
        done, t, n = False, 0, 0
        while not done:
            if t % every == 0:
                for h, b in grid[n % len(grid) :] + grid[: n % len(grid)]:
                    t0 = time.perf_counter()
                    sim.planner_action(objective, horizon=h, beam_width=b)
                    times[f"H{h}_B{b}"].append(round(1e3 * (time.perf_counter() - t0), 3))
                n += 1
            action = sim.planner_action(objective, horizon=REFERENCE[0], beam_width=REFERENCE[1])
            _, _, terminated, truncated, _ = env.step(action)
            done, t = terminated or truncated, t + 1
    finally:
        env.close()
    write_json(out / f"timing_{case}.json", times)


def summarize(
    out: Path, cases: Sequence[str], grid: Sequence[tuple[int, int]], clairvoyant: Sequence[tuple[int, int]] = ()
) -> list[dict[str, Any]]:
    rows = []
    for case in cases:
        lower = CASES[case][4]
        ref = {e["seed"]: e["metric"] for e in load_point(point_path(out, case, *REFERENCE))["episodes"]}
        for kind, points in (("nonmyopic", grid), ("clairvoyant", clairvoyant)):
            for h, b in points:
                eps = load_point(point_path(out, case, h, b, kind))["episodes"]
                if not eps:
                    continue
                metric = {e["seed"]: e["metric"] for e in eps}
                est = mean_ci([metric[s] for s in sorted(metric)])
                common = sorted(set(metric) & set(ref))
                diff = None
                if ((h, b) != REFERENCE or kind != "nonmyopic") and len(common) >= 2:
                    d, _ = paired_difference(
                        [metric[s] for s in common], [ref[s] for s in common], lower_is_better=lower
                    )
                    base = float(np.mean([ref[s] for s in common]))
                    diff = (d, base, len(common))
                decisions = np.concatenate([np.asarray(e["decision_ms"]) for e in eps])
                timing = out / f"timing_{case}.json"
                same = (
                    json.loads(timing.read_text()).get(f"H{h}_B{b}")
                    if timing.exists() and kind == "nonmyopic"
                    else None
                )
                rows.append(
                    {
                        "case": case,
                        "kind": kind,
                        "H": h,
                        "B": b,
                        "n": len(eps),
                        "estimate": est,
                        "decision_ms": float(np.median(decisions)),
                        "decision_p90_ms": float(np.percentile(decisions, 90)),
                        "same_states_ms": float(np.median(same)) if same else float("nan"),
                        "diff": diff,
                    }
                )
    return rows


def table(rows: Sequence[dict[str, Any]], command: str) -> str:
    lines = [
        "# The planners' frontier (`benchmarks/frontier.py`)\n",
        "The beam search (`nonmyopic:horizon=H,beam_width=B`) on the first N seeds of the dev split: the env's "
        "metric (mean and 95 % bootstrap CI over seeds) against the median decision time (one `planner_action` "
        "call with the Python call, every step of the point's episodes, this run, one thread on a shared 2-core "
        f"machine). Paired: the mean difference to H {REFERENCE[0]}, B {REFERENCE[1]} on their common seeds "
        "(negative is better for tr P and the ANMSE, positive for the return), with its CI and in % of the "
        "reference's mean on those seeds. Expensive points have fewer seeds: read N and the CI. The in-episode "
        "times of different points ran at different times of a shared machine (its load varied 2-12 on 2 cores), "
        "so they compare badly; the column 'at the same states' (and the figures' x axis) is the median over the "
        "states of one episode driven by the reference, one decision of every point in turn per state, in one "
        "pass (`time_states`): compare decision times there.\n",
        *(
            [
                "The rows 'clairvoyant' (and the figures' dashed lines) are the same search given the truth "
                "(`clairvoyant:horizon=H,beam_width=B`: P(connected) = 1{true SNR >= T} per truth cell, the "
                "target's true path), paired with the reference: an analysis tool that reads the truth, not a "
                "policy, and not a bound (with a 0/1 P(connected) a robot far from every connected cell sees "
                "J_tgt = 0 on every path: a blind beam, `planning::plan_horizon_clairvoyant`; "
                "benchmarks/clairvoyant.md splits it into the channel's truth and the target's).\n"
            ]
            if any(r["kind"] == "clairvoyant" for r in rows)
            else []
        ),
        f"Reproduce: `{command}`\n",
    ]
    for case in dict.fromkeys(r["case"] for r in rows):
        env_id, preset, _, label, _ = CASES[case]
        lines += [
            f"\n## {env_id.split('/')[-1]}, {preset}\n",
            f"![{case}](figures/frontier_{case}.png)\n",
            f"| H | B | N | {label} (95 % CI) | vs H {REFERENCE[0]} B {REFERENCE[1]} (paired) | decision at the same "
            "states, median [ms] | in its episodes: median [ms] | p90 [ms] |",
            "|---:|---:|---:|---|---|---:|---:|---:|",
        ]
        mine = [r for r in rows if r["case"] == case]
        for r in sorted(mine, key=lambda r: (r["kind"] != "nonmyopic", r["H"], r["B"])):
            e = r["estimate"]
            clair = r["kind"] == "clairvoyant"
            if r["diff"] is None:
                vs = "reference" if (r["H"], r["B"]) == REFERENCE and not clair else ""
            else:
                d, base, n = r["diff"]
                vs = f"{d.mean:+.4g} [{d.low:+.4g}, {d.high:+.4g}] ({100 * d.mean / base:+.0f} %, {n} seeds)"
            same = "-" if np.isnan(r["same_states_ms"]) else f"{r['same_states_ms']:.2f}"
            h = f"clairvoyant, H {r['H']}" if clair else str(r["H"])
            lines.append(
                f"| {h} | {r['B']} | {r['n']} | {e.mean:.4g} [{e.low:.4g}, {e.high:.4g}] | {vs} | "
                f"{same} | {r['decision_ms']:.2f} | {r['decision_p90_ms']:.2f} |"
            )
    return "\n".join(lines) + "\n"


def plot(rows: Sequence[dict[str, Any]], out_dir: Path) -> None:
    from baselines.style import MARKERS, curve_style, figure

    for case in dict.fromkeys(r["case"] for r in rows):
        env_id, preset, _, label, _ = CASES[case]
        fig = figure(5.0, 3.4)
        ax = fig.add_subplot()
        mine = [r for r in rows if r["case"] == case and r["kind"] == "nonmyopic"]
        for r in rows:
            if r["case"] == case and r["kind"] == "clairvoyant":
                ax.axhline(
                    r["estimate"].mean,
                    color="0.4",
                    linestyle="--",
                    linewidth=1.0,
                    label=f"clairvoyant H {r['H']} B {r['B']} (reads the truth)",
                )
        for i, h in enumerate(sorted({r["H"] for r in mine})):
            pts = sorted((r for r in mine if r["H"] == h), key=lambda r: r["B"])
            x = [r["same_states_ms"] if np.isfinite(r["same_states_ms"]) else r["decision_ms"] for r in pts]
            y = [r["estimate"].mean for r in pts]
            err = [
                [r["estimate"].mean - r["estimate"].low for r in pts],
                [r["estimate"].high - r["estimate"].mean for r in pts],
            ]
            ax.errorbar(x, y, yerr=err, marker=MARKERS[i % len(MARKERS)], capsize=2, label=f"H {h}", **curve_style(i))
            for r in pts:
                ax.annotate(
                    f"B{r['B']}",
                    (x[pts.index(r)], r["estimate"].mean),
                    fontsize=7,
                    xytext=(3, 3),
                    textcoords="offset points",
                )
        ax.set_xscale("log")
        ax.set_xlabel("median decision time at the same states [ms]")
        ax.set_ylabel(label)
        ax.set_title(f"{env_id.split('/')[-1]} {preset}: beam search (dev seeds)", fontsize=9)
        ax.legend(fontsize=8)
        write_figure(out_dir / f"frontier_{case}.png", fig)


def report(
    out: Path,
    cases: Sequence[str],
    grid: Sequence[tuple[int, int]],
    command: str,
    clairvoyant: Sequence[tuple[int, int]] = (),
) -> None:
    rows = summarize(out, cases, grid, clairvoyant)
    if rows:
        write_text(out.with_suffix(".md"), table(rows, command))
        plot(rows, out.parent / "figures")


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.frontier", description=__doc__.split("\n\n")[0])
    parser.add_argument("--presets", default="paper_tracking,tracking_wall,tracking_orbit", help=f"of {list(CASES)}")
    parser.add_argument("--horizons", default="6,12,24")
    parser.add_argument("--beams", default="4,16,64,256,1024")
    parser.add_argument("--skip", default="", help="points of the grid left out, as HxB: 24x1024,24x512")
    parser.add_argument("--budget-s", type=float, default=3000.0, help="wall time shared by the points (after pilots)")
    parser.add_argument("--min-seeds", type=int, default=5)
    parser.add_argument("--max-seeds", type=int, default=100)
    parser.add_argument("--deadline", default=None, help="HH:MM UTC: start no episode after it")
    parser.add_argument("--out", default=str(ROOT / "frontier"), help="checkpoints in <out>/points, table <out>.md")
    parser.add_argument("--resume", action="store_true", help="keep the checkpoints of an earlier run")
    parser.add_argument("--report-only", action="store_true", help="rewrite the table and figures, run nothing")
    parser.add_argument("--timing-only", action="store_true", help="only the pass at the same states, then report")
    parser.add_argument(
        "--clairvoyant", default="", help="HxB points of the clairvoyant reference (reads the truth), e.g. 12x16"
    )
    parser.add_argument("--clairvoyant-seeds", type=int, default=50, help="its seeds: the reference's first N")
    parser.add_argument("--clairvoyant-only", action="store_true", help="run only the clairvoyant points, then report")
    args = parser.parse_args(argv)
    cases = [c.strip() for c in args.presets.split(",") if c.strip()]
    for c in cases:
        if c not in CASES:
            parser.error(f"unknown preset {c!r}; valid: {', '.join(CASES)}")
    skip = {tuple(int(x) for x in hb.split("x")) for hb in args.skip.split(",") if hb}
    grid = [(h, b) for h in _ints(args.horizons) for b in _ints(args.beams) if (h, b) not in skip]
    if REFERENCE not in grid:
        grid.append(REFERENCE)
    out = Path(args.out)
    command = "python -m benchmarks.frontier " + " ".join(
        f"--{k.replace('_', '-')} {v}"
        for k, v in (
            ("presets", args.presets),
            ("horizons", args.horizons),
            ("beams", args.beams),
            ("skip", args.skip),
            ("budget_s", args.budget_s),
            ("min_seeds", args.min_seeds),
            ("max_seeds", args.max_seeds),
        )
        if v != ""
    )
    if Path(args.out) != ROOT / "frontier":
        command += f" --out {args.out}"
    clair = [(int(hb.split("x")[0]), int(hb.split("x")[1])) for hb in args.clairvoyant.split(",") if hb]
    clair_command = f"{command} --clairvoyant {args.clairvoyant} --clairvoyant-seeds {args.clairvoyant_seeds}"
    if clair:
        command += f"`; then `{clair_command} --clairvoyant-only"
    if args.report_only or args.timing_only:
        for case in cases if args.timing_only else ():
            time_states(out, case, grid)
        report(out, cases, grid, command, clair)
        return 0
    if args.clairvoyant_only:
        run_clairvoyant(out, cases, clair, args.clairvoyant_seeds)
        report(out, cases, grid, command, clair)
        return 0
    if not args.resume and (out / "points").exists():
        parser.error(f"{out / 'points'} exists: pass --resume to continue it (or remove it)")
    deadline = None
    if args.deadline:
        hh, mm = (int(x) for x in args.deadline.split(":"))
        now = dt.datetime.now(dt.UTC)
        deadline = now.replace(hour=hh, minute=mm, second=0, microsecond=0).timestamp()
    seeds = list(DEV.seeds(args.max_seeds))
    points = [(c, h, b) for c in cases for h, b in grid]
    # Pilots: one episode per point (the first dev seed), cheapest first by H * B.
    for c, h, b in sorted(points, key=lambda p: p[1] * p[2]):
        run_episodes(c, h, b, seeds[:1], point_path(out, c, h, b), deadline)
        print(f"pilot {c} H{h} B{b}: {load_point(point_path(out, c, h, b))['episodes'][0]['wall_s']:.1f} s", flush=True)
    share = args.budget_s / len(points)
    # One pilot episode is a noisy cost on a shared machine: each point's cost is the fit of log(wall time)
    # on [1, log H, log B] over its case's pilots.
    fitted = {}
    for case in cases:
        mine = [(h, b) for c, h, b in points if c == case]
        x = np.array([[1.0, np.log(h), np.log(b)] for h, b in mine])
        y = np.log([max(load_point(point_path(out, case, h, b))["episodes"][0]["wall_s"], 1e-3) for h, b in mine])
        coef = np.linalg.lstsq(x, y, rcond=None)[0]
        fitted.update({(case, h, b): float(np.exp(row @ coef)) for (h, b), row in zip(mine, x, strict=True)})
    plan = []
    for c, h, b in points:
        pilot = fitted[(c, h, b)]
        n = int(np.clip(share // max(pilot, 1e-3), args.min_seeds, args.max_seeds))
        plan.append((n * pilot, c, h, b, n))
    # The reference is paired with every point: it gets at least the seeds of the case's largest point (up to
    # 100), and runs first.
    for i, (_, c, h, b, n) in enumerate(plan):
        if (h, b) == REFERENCE:
            most = max(m for _, c2, _, _, m in plan if c2 == c)
            n = max(n, min(most, 100))
            plan[i] = (-1.0, c, h, b, n)
    write_json(out / "plan.json", [{"case": c, "H": h, "B": b, "seeds": n, "est_s": s} for s, c, h, b, n in plan])
    for est, c, h, b, n in sorted(plan):
        print(f"{c} H{h} B{b}: {n} seeds" + (f", about {est:.0f} s" if est >= 0 else " (reference)"), flush=True)
        run_episodes(c, h, b, seeds[:n], point_path(out, c, h, b), deadline)
        report(out, cases, grid, command)
    for case in cases:
        time_states(out, case, grid)
    run_clairvoyant(out, cases, clair, args.clairvoyant_seeds, deadline)
    report(out, cases, grid, command, clair)
    return 0


def run_clairvoyant(
    out: Path, cases: Sequence[str], points: Sequence[tuple[int, int]], n: int, deadline: float | None = None
) -> None:
    """The clairvoyant points on the first ``n`` seeds of each case's reference (the first dev seeds without one)."""
    for case in cases:
        ref = sorted(e["seed"] for e in load_point(point_path(out, case, *REFERENCE))["episodes"])
        seeds = ref[:n] if ref else list(DEV.seeds(n))
        for h, b in points:
            print(f"{case} clairvoyant H{h} B{b}: {len(seeds)} seeds", flush=True)
            run_episodes(case, h, b, seeds, point_path(out, case, h, b, "clairvoyant"), deadline, "clairvoyant")


if __name__ == "__main__":
    raise SystemExit(main())
