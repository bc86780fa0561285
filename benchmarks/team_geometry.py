"""The view geometry of team policies on ``team_tracking`` (docs/team.md, "A learned team"): per policy, over the
first ``--episodes`` seeds of ``--split`` and the steady-state steps 21-200, the robots' distance to the true target
[m], its mean deviation from the sweet spot r_s = 5 m (g(r) doubles 0.45 m off it), the distance between the robots
[m], the angle between their lines of sight to the target [deg] (mean, and the median over seeds of the per-seed
means), and the station's mean tr P [m^2] (all steps and steps 21-200).

    python -m benchmarks.team_geometry --split validation --episodes 10 \\
        --policies independent:tgt,sequential:trace_p,agent,team_sb3:train/agents/team/team_tracking_indexed
"""

from __future__ import annotations

import argparse

import numpy as np

R_S = 5.0  # the sweet spot of g(r) [m] (benchmarks/team_tracking_bound.py)
STEADY = 20  # steps 21-200


def geometry(spec: str, seeds: list[int], preset: str = "team_tracking") -> dict[str, float]:
    """The means above of two-robot ``spec`` (a ``baselines.team`` policy) on ``seeds``."""
    from commaware.team import TeamEnv

    from baselines.team import make_team_policy, run_episode

    env = TeamEnv(task="target_tracking", scenario=preset)
    if env.team.n_robots != 2:
        raise ValueError(f"invalid preset: two robots, {preset!r} has {env.team.n_robots}")
    policy = make_team_policy(spec, preset)
    rows: dict[str, list[float]] = {k: [] for k in ("dist", "dev", "apart", "angle", "trace_p", "trace_p_steady")}
    for s in seeds:
        rec = run_episode(env, policy, int(s), spec, preset)
        tg, trace_p = rec.target[STEADY + 1 :], rec.trace_p
        robots = rec.robots[:, STEADY + 1 :]  # (2, T, 2)
        v = robots - tg[None]
        d = np.linalg.norm(v, axis=2)
        cos = np.sum(v[0] * v[1], axis=1) / np.maximum(d[0] * d[1], 1e-12)
        rows["dist"].append(float(d.mean()))
        rows["dev"].append(float(np.abs(d - R_S).mean()))
        rows["apart"].append(float(np.linalg.norm(robots[0] - robots[1], axis=1).mean()))
        rows["angle"].append(float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).mean()))
        rows["trace_p"].append(float(np.mean(trace_p)))
        rows["trace_p_steady"].append(float(np.mean(trace_p[STEADY:])))
    out = {k: float(np.mean(v)) for k, v in rows.items()}
    out["angle_median"] = float(np.median(rows["angle"]))
    return out


def main(argv: list[str] | None = None) -> int:
    from baselines.seeds import get_split

    ap = argparse.ArgumentParser(prog="python -m benchmarks.team_geometry", description=__doc__.split("\n")[0])
    ap.add_argument("--policies", default="independent:tgt,sequential:trace_p,agent")
    ap.add_argument("--split", default="validation", choices=["dev", "validation"])
    ap.add_argument("--episodes", type=int, default=10)
    args = ap.parse_args(argv)
    seeds = [int(s) for s in get_split(args.split).seeds(args.episodes)]
    print(f"team_tracking, {args.split} seeds {seeds[0]}-{seeds[-1]}, steps 21-200 (tr P: also all steps)")
    print("policy | distance to target [m] | mean abs(distance - 5 m) | robots apart [m] | angle [deg] (median) | tr P")
    for spec in args.policies.split(","):
        g = geometry(spec, seeds)
        print(
            f"{spec} | {g['dist']:.2f} | {g['dev']:.2f} | {g['apart']:.2f} | {g['angle']:.0f} ({g['angle_median']:.0f})"
            f" | {g['trace_p']:.4f} (steps 21-200: {g['trace_p_steady']:.4f})"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
