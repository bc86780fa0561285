"""How fragile are the greedy planners to small action errors? ``python -m benchmarks.planner_fragility``.

Each row runs a greedy planner on the dev seeds 10000-10099 (200 steps) with its action u / u_max scaled by
``scale`` and N(0, noise^2) added per component (seeded by the episode seed), and prints the mean episode return,
the mean time-averaged tr P(t|t) [m^2] and the share of episodes with a return below 10. It explains why a residual
agent over greedy J_tot cannot stay near its planner (train/agents/README.md): a 1 % shorter step breaks J_tot.

``--table edges`` explains it: for each move it prints how close the planned next position lies to the edge of
its truth cell (where the belief is read, ``PlanContext::cells``), and how often a step 0.1 % short (scale 0.999)
lands in another cell than the planned one, with the mean p_connect and the packets received.
"""

from __future__ import annotations

import argparse

import numpy as np

from baselines.runner import make_env

CASES = ((1.0, 0.0), (0.999, 0.0), (0.99, 0.0), (0.98, 0.0), (1.0, 1e-3), (1.0, 1e-2))
PLANNERS = (("commaware/CommAware-v0", "tot"), ("commaware/TargetTracking-v0", "tgt"))


def run(env_id: str, objective: str, scale: float, noise: float, seeds: range) -> tuple[float, float, float]:
    env = make_env(env_id, "paper_tracking")
    returns, trace_p = [], []
    for seed in seeds:
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        total, tp = 0.0, []
        for _ in range(200):
            a = np.asarray(env.unwrapped.planner_action(objective), dtype=np.float64) * scale
            a = np.clip(a + noise * rng.standard_normal(2), -1, 1).astype(np.float32)
            _, r, _, _, info = env.step(a)
            total += float(r)
            tp.append(info["trace_p"])
        returns.append(total)
        trace_p.append(float(np.mean(tp)))
    env.close()
    return float(np.mean(returns)), float(np.mean(trace_p)), float(np.mean(np.array(returns) < 10))


def edges(env_id: str, objective: str, scale: float, seeds: range) -> tuple[float, ...]:
    """Share of steps that move, share of planned positions within 1 mm of a cell edge, their median distance to
    it [mm], share of moves ending in another cell than planned, mean p_connect, share of packets received."""
    env = make_env(env_id, "paper_tracking")
    scenario = env.unwrapped.scenario.to_dict()
    res, u_max = float(scenario["resolution"]), float(scenario["u_max"])
    origin = np.array([scenario["x"][0], scenario["y"][0]], dtype=np.float64)

    def position() -> np.ndarray:
        return np.asarray(env.unwrapped.render_state()["trajectory"][-1], dtype=np.float64)

    def cell(p: np.ndarray) -> tuple[int, ...]:
        return tuple(np.floor((p - origin) / res).astype(int))

    moved, edge, wrong, p_connect, received = [], [], [], [], []
    for seed in seeds:
        env.reset(seed=seed)
        q = position()
        for _ in range(200):
            a0 = np.asarray(env.unwrapped.planner_action(objective), dtype=np.float64)
            planned = q + a0 * u_max
            _, _, _, _, info = env.step(np.clip(a0 * scale, -1, 1).astype(np.float32))
            q, moves = position(), bool(np.hypot(*a0) > 1e-12)
            moved.append(moves)
            if moves:
                f = (planned - origin) / res
                edge.append(float(np.min(np.abs(f - np.round(f)))) * res)
                wrong.append(cell(planned) != cell(q))
            p_connect.append(info["p_connect"])
            received.append(info["received"])
    env.close()
    e = np.array(edge)
    return (
        float(np.mean(moved)),
        float(np.mean(e < 1e-3)),
        float(np.median(e) * 1e3),
        float(np.mean(wrong)),
        float(np.mean(p_connect)),
        float(np.mean(received)),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.planner_fragility", description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--table", choices=("returns", "edges"), default="returns")
    args = parser.parse_args(argv)
    seeds = range(10000, 10000 + args.episodes)
    if args.table == "edges":
        print(
            "| env | planner | scale | steps that move | planned within 1 mm of a cell edge | median distance to the "
            "edge [mm] | moves ending in another cell | mean p_connect | received |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|"
        )
        for env_id, objective in PLANNERS:
            for scale in (1.0, 0.999):
                m, e, d, w, pc, rec = edges(env_id, objective, scale, seeds)
                name = env_id.split("/")[1]
                print(
                    f"| {name} | greedy_{objective} | {scale} | {m:.0%} | {e:.0%} | {d:.2f} | {w:.0%} | {pc:.2f} | "
                    f"{rec:.0%} |",
                    flush=True,
                )
        return 0
    print("| env | planner | scale | noise | return | tr P [m^2] | return < 10 |\n|---|---|---:|---:|---:|---:|---:|")
    for env_id, objective in PLANNERS:
        for scale, noise in CASES:
            ret, tp, low = run(env_id, objective, scale, noise, seeds)
            name = env_id.split("/")[1]
            print(f"| {name} | greedy_{objective} | {scale} | {noise} | {ret:.1f} | {tp:.2f} | {low:.0%} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
