"""Paired evaluation of the team planners (``commaware._core.Team.planner_actions``) on a team preset.

A policy is ``<team>:<objective>``: ``team`` ``independent`` (each robot blind to the others) or ``sequential``
(robots choose in turn, conditioning on the earlier robots' choices), ``objective`` a ``planner_action``
objective or ``trace_p`` (the team's A-optimal objective, ``commaware_core::team::planning``); ``random`` draws
uniform actions. Every policy runs on the same seeds of one split (``baselines.seeds``), so differences are
paired. Per episode: the station's mean tr P over steps 1..T [m^2], its ANMSE per step, packets received.

    python -m baselines.team --preset team_tracking --policies independent:tgt,sequential:trace_p \\
        --reference independent:tgt --episodes 100 --split dev --out runs/team/team_tracking.json

``--n-robots`` overrides the preset's team size (e.g. 1 for the single-robot reference of ``team_learning``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

import numpy as np
from commaware import _core

from baselines import seeds as seed_splits
from baselines.stats import mean_ci, paired_difference


def run_episode(team: _core.Team, policy: str, seed: int) -> dict[str, Any]:
    """One episode of ``policy`` from ``seed``: per-step station tr P, ANMSE and packets received."""
    team.reset(seed)
    steps = int(team.to_dict()["max_episode_steps"])
    rng = np.random.default_rng(seed)
    discrete = team.to_dict()["action_type"] == "discrete"
    n = team.n_robots
    trace_p, anmse, received = [], [], []
    for _ in range(steps):
        if policy == "random":
            a = (
                rng.integers(0, team.scenario.n_discrete_actions, size=n)
                if discrete
                else rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
            )
        else:
            mode, objective = policy.split(":", 1)
            a = team.planner_actions(mode, objective)
        _, _, _, _, info = team.step(a)
        trace_p.append(info["trace_p"])
        anmse.append(info["anmse"])
        received.append(info["n_received"])
    return {
        "seed": seed,
        "mean_trace_p": float(np.mean(trace_p)),
        "final_anmse": anmse[-1],
        "anmse": anmse,
        "received_fraction": float(np.sum(received)) / (n * steps),
    }


def evaluate(preset: str, policies: list[str], seeds: range, overrides: dict[str, Any]) -> dict[str, Any]:
    """Every policy on every seed (the same team scenario)."""
    team = _core.Team(preset, **overrides)
    out: dict[str, Any] = {"preset": preset, "overrides": overrides, "seeds": [seeds.start, seeds.stop], "runs": {}}
    for p in policies:
        t0 = time.perf_counter()
        out["runs"][p] = [run_episode(team, p, s) for s in seeds]
        out.setdefault("wall_s", {})[p] = time.perf_counter() - t0
    return out


def summary(result: dict[str, Any], reference: str | None, metric: str) -> list[str]:
    """One line per policy: the metric's mean with its CI, and the paired difference to ``reference``."""
    lines = []
    runs = result["runs"]
    for p, eps in runs.items():
        v = np.array([e[metric] for e in eps])
        m = mean_ci(v)
        line = f"{p:28s} {metric} {m.mean:.5g} [{m.low:.5g}, {m.high:.5g}]"
        line += f"  received {np.mean([e['received_fraction'] for e in eps]):.3f}"
        if reference is not None and p != reference:
            r = np.array([e[metric] for e in runs[reference]])
            d, wins = paired_difference(v, r)
            line += f"  vs {reference}: {100 * d.mean / r.mean():+.1f} % [{100 * d.low / r.mean():+.1f}, "
            line += f"{100 * d.high / r.mean():+.1f}], better on {100 * wins:.0f} % of seeds"
        lines.append(line)
    return lines


def steps_to_reach(episodes: list[dict[str, Any]], targets: list[dict[str, Any]]) -> np.ndarray:
    """Per seed, the first step t (1-based) at which the station's ANMSE of ``episodes`` is at most the final ANMSE
    of ``targets`` (the same seeds, e.g. one robot); ``inf`` where it never gets there."""
    out = []
    for e, r in zip(episodes, targets, strict=True):
        if e["seed"] != r["seed"]:
            raise ValueError(f"invalid targets: seed {r['seed']} against {e['seed']}: not paired")
        below = np.flatnonzero(np.asarray(e["anmse"]) <= r["final_anmse"])
        out.append(below[0] + 1.0 if below.size else np.inf)
    return np.asarray(out)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", required=True)
    ap.add_argument("--policies", required=True, help="comma-separated <team>:<objective> or random")
    ap.add_argument("--reference", default=None)
    ap.add_argument("--metric", default="mean_trace_p", choices=["mean_trace_p", "final_anmse"])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--split", default="dev", choices=["dev", "test", "validation"])
    ap.add_argument("--n-robots", type=int, default=None)
    ap.add_argument(
        "--reach",
        default=None,
        help="a result JSON of the same seeds (e.g. --n-robots 1): report the steps each policy needs to reach its "
        "first policy's final ANMSE",
    )
    ap.add_argument("--results", default=None, help="read the episodes from this JSON (of --out) instead of running")
    ap.add_argument("--out", default=None, help="JSON file of every episode (written atomically)")
    args = ap.parse_args(argv)
    policies = args.policies.split(",")
    if args.reference is not None and args.reference not in policies:
        raise SystemExit(f"--reference {args.reference!r} is not one of --policies")
    overrides = {} if args.n_robots is None else {"n_robots": args.n_robots, "robot_starts": None}
    seeds = seed_splits.get_split(args.split).seeds(args.episodes)
    if args.results:
        with open(args.results) as f:
            result = json.load(f)
        result["runs"] = {p: result["runs"][p] for p in policies}
    else:
        result = evaluate(args.preset, policies, seeds, overrides)
        result["split"] = args.split
    for line in summary(result, args.reference, args.metric):
        print(line)
    if args.reach:
        with open(args.reach) as f:
            ref = json.load(f)
        ref_policy = next(iter(ref["runs"]))
        steps = int(_core.Team(args.preset, **overrides).to_dict()["max_episode_steps"])
        for p, eps in result["runs"].items():
            t = steps_to_reach(eps, ref["runs"][ref_policy])
            frac = t / steps
            print(
                f"{p:28s} steps to reach {ref_policy} (N = {ref['overrides'].get('n_robots', '?')})'s final ANMSE: "
                f"median {np.median(t):.0f} of {steps} ({np.median(frac):.2f}), mean fraction "
                f"{np.mean(np.minimum(frac, 1.0)):.2f}, within half the steps on {100 * np.mean(frac <= 0.5):.0f} % "
                "of seeds"
            )
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        tmp = args.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(result, f)
        os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
