"""How far below N independent greedy planners a team planner can get on ``team_tracking`` (docs/team.md).

Two parts:

1. The measured split of the station's mean tr P [m^2] (dev seeds, ``baselines.team``'s episodes): steps 1-3 (the
   approach from P0 = I, the same for every planner), steps 4-20 and steps 21-200 (steady state).
2. The steady state of two robots on the sweet-spot ring (r = r_s = 5 m) at angle phi between their lines of sight,
   the sensing (Eq. 16-18: eta 0.05, eps 0.01 m^2, rho 5, Theta 0.04 I m^2) taken at the predicted target and
   averaged over the target's one-step prediction error x(t+1) ~ N(x^(t+1|t), P(t+1|t)) (Monte Carlo, 200,000
   draws, seed 0): the fixed point of J = (J^-1 + Theta)^-1 + sum_i E_x[Lambda^-1(q_i, x)]. A robot moves to where
   it expects the target; the target then moves by Theta's random walk, and g(r) doubles 0.45 m off r_s.

    python -m benchmarks.team_tracking_bound --episodes 20
"""

from __future__ import annotations

import argparse

import numpy as np

ETA, EPS, RHO, R_S = 0.05, 0.01, 5.0, 5.0
THETA = 0.04 * np.eye(2)


def _info(q: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """E_x[Lambda^-1(q, x)] over the target positions ``xs`` (n, 2)."""
    v = q - xs
    r = np.hypot(v[:, 0], v[:, 1])
    u = v / r[:, None]
    w = np.stack([-u[:, 1], u[:, 0]], 1)
    g = ETA * (r - R_S) ** 2 + EPS
    along = np.einsum("ni,nj->nij", u, u) / g[:, None, None]
    across = np.einsum("ni,nj->nij", w, w) / (RHO * g)[:, None, None]
    return (along + across).mean(0)


def steady_trace_p(phi_deg: float, averaged: bool, draws: int = 200_000) -> float:
    """Steady-state tr P [m^2] of two robots at angle ``phi_deg`` on the sweet-spot ring (module docs)."""
    z = np.random.default_rng(0).standard_normal((draws, 2))
    phi = np.radians(phi_deg)
    qs = [R_S * np.array([1.0, 0.0]), R_S * np.array([np.cos(phi), np.sin(phi)])]
    j = 50.0 * np.eye(2)
    for _ in range(60):
        p_pred = np.linalg.inv(j) + THETA
        xs = z @ np.linalg.cholesky(p_pred).T if averaged else np.zeros((1, 2))
        j = np.linalg.inv(p_pred) + sum(_info(q, xs) for q in qs)
    return float(np.trace(np.linalg.inv(j)))


def phases(episodes: int, policies: list[str]) -> dict[str, np.ndarray]:
    """Per policy, the per-step tr P averaged over the first ``episodes`` dev seeds."""
    from commaware.team import TeamEnv

    from baselines import team
    from baselines.seeds import get_split

    env = TeamEnv(task="target_tracking", scenario="team_tracking")
    seeds = get_split("dev").seeds(episodes)
    out = {}
    for spec in policies:
        policy = team.make_team_policy(spec, "team_tracking")
        out[spec] = np.mean([team.run_episode(env, policy, s, spec, "team_tracking").trace_p for s in seeds], axis=0)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.team_tracking_bound", description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=20)
    args = ap.parse_args(argv)
    policies = ["independent:tgt", "sequential:trace_p", "sequential:trace_p:horizon=12,beam_width=16"]
    tr = phases(args.episodes, policies)
    ref = tr[policies[0]]
    print(f"team_tracking, {args.episodes} dev seeds: mean tr P [m^2] (steps 1-3 as their share of the 200-step mean)")
    print("| policy | mean | steps 1-3 (sum / 200) | steps 4-20 | steps 21-200 | steps 21-200 vs independent tgt |")
    print("|---|---:|---:|---:|---:|---:|")
    for spec, m in tr.items():
        rel = 100 * (m[20:].mean() / ref[20:].mean() - 1)
        print(
            f"| {spec} | {m.mean():.4f} | {m[:3].sum() / len(m):.4f} | {m[3:20].mean():.4f} | {m[20:].mean():.4f} "
            f"| {rel:+.1f} % |"
        )
    print("\nsteady state on the sweet-spot ring [m^2]: angle, sensing at the predicted target, averaged")
    for phi in (0, 45, 90):
        print(f"| {phi} deg | {steady_trace_p(phi, False):.4f} | {steady_trace_p(phi, True):.4f} |")
    best = steady_trace_p(90, True)
    seq = tr[policies[1]]
    bound = (seq[:3].sum() + (len(seq) - 3) * best) / len(seq)
    print(
        f"\nsteps 1-3 as measured, then every step at the 90-degree averaged steady state: mean {bound:.4f}, "
        f"{100 * (bound / ref.mean() - 1):+.1f} % against independent tgt's {ref.mean():.4f}"
    )


if __name__ == "__main__":
    main()
