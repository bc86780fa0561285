"""The cost of a team step against N single-robot steps (``commaware._core.Team`` vs ``commaware._core.Sim``).

The paper's workspace (``paper_tracking``: 100 x 100 truth cells, 32 x 32 belief maps, 100 cells known at
reset). Every robot sweeps its own strip of the workspace at full speed (each step a new truth cell), so the
station gains N measurements per step. Two link settings: ``always connected`` (T = -150 dB: every packet
arrives, every robot reads the station's belief) and the paper's T = -55 dB (a robot far from q_b holds the
station's belief plus its backlog, a block over the station's factor that each delivery of the others downdates).

The comparison is at equal station size k: the median team step over a window of 4 steps starting where the
station holds k measurements (it ends at k + 4 N), against N times the median single-robot step (one ``Sim`` on
the same sweep) over the 4 steps around the team window's middle, k + 2 (N - 1). Best of 3 episodes each.
Measured in one process, one thread (``RAYON_NUM_THREADS=1``), interleaved, through the bare bindings
(observation dicts included).
"""

from __future__ import annotations

import os
import time

import numpy as np
from commaware import _core

K_AT = (200, 400)
WINDOW = 4
NS = (1, 2, 3, 4, 8)


def _strip_starts(n: int) -> list[tuple[float, float]]:
    return [(0.25, 0.25 + 6.0 * i) for i in range(n)]


def _sweep(start_x: float, steps: int) -> np.ndarray:
    """Full-speed back-and-forth along x (a new 0.5 m cell every step), one row up at each end."""
    out, px, d = [], start_x, 1.0
    for _ in range(steps):
        if not (0.0 < px + d < 50.0):
            out.append((0.0, 1.0))
            d = -d
        else:
            out.append((d, 0.0))
            px += d
    return np.asarray(out, dtype=np.float64)


def _median_step(step, actions: np.ndarray, skip: int, window: int) -> float:
    for a in actions[:skip]:
        step(a)
    times = []
    for a in actions[skip : skip + window]:
        t0 = time.perf_counter()
        step(a)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def measure(threshold_db: float, quick: bool) -> list[tuple[int, int, float, float]]:
    """(N, k, team step [us], N x single step [us]) rows."""
    reps = 1 if quick else 3
    rows = []
    for k in K_AT:
        scenario = _core.Scenario(
            "paper_tracking", threshold_db=threshold_db, max_episode_steps=400, robot_start=(0.25, 0.25)
        )
        sim = _core.Sim(scenario)
        for n in NS:
            single_s = k - 100 + (WINDOW * (n - 1)) // 2
            single_actions = _sweep(0.25, single_s + WINDOW)
            team_s = (k - 100) // n
            team = _core.Team(
                "paper_tracking",
                threshold_db=threshold_db,
                n_robots=n,
                robot_starts=_strip_starts(n),
                max_episode_steps=400,
            )
            sweeps = np.stack([_sweep(0.25, team_s + WINDOW) for _ in range(n)], axis=1)
            best_team, best_single = np.inf, np.inf
            for r in range(reps):
                team.reset(r)
                best_team = min(best_team, _median_step(team.step, sweeps, team_s, WINDOW))
                sim.reset(r)
                best_single = min(best_single, _median_step(sim.step, single_actions, single_s, WINDOW))
            rows.append((n, k, 1e6 * best_team, 1e6 * n * best_single))
    return rows


BATCH_MS = (4, 16)
BATCH_STEPS = 40


def _median_call(step, n_steps: int) -> float:
    times = []
    for _ in range(n_steps):
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _batch_row(m: int, reps: int, n_steps: int) -> tuple[int, float, float, float, float]:
    import supersuit as ss
    from commaware.team import TeamEnv
    from commaware.team.vector import TeamVectorEnv

    n = 2
    rng = np.random.default_rng(0)
    batch = _core.BatchTeam(m, "team_tracking", num_threads=1)
    teams = [_core.Team("team_tracking") for _ in range(m)]
    native = TeamVectorEnv(m, scenario="team_tracking", num_threads=1)
    reference = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(TeamEnv(scenario="team_tracking")), m, num_cpus=0, base_class="gymnasium"
    )
    next_seeds = np.zeros(m, dtype=np.uint64)

    def actions() -> np.ndarray:
        return rng.uniform(-1, 1, size=(m * n, 2))

    def loop() -> None:
        a = actions()
        for k, t in enumerate(teams):
            t.step(a[k * n : (k + 1) * n])

    calls = (
        lambda: batch.step(actions(), next_seeds),
        loop,
        lambda: native.step(actions().astype(np.float32)),
        lambda: reference.step(actions().astype(np.float32)),
    )
    best = [np.inf] * len(calls)
    for r in range(reps):
        seeds = np.arange(m, dtype=np.uint64) + 10 * r
        batch.reset(seeds)
        for k, t in enumerate(teams):
            t.reset(int(seeds[k]))
        native.reset(seed=r)
        reference.reset(seed=r)
        for j, call in enumerate(calls):
            best[j] = min(best[j], _median_call(call, n_steps))
    return (m, *(1e6 * b for b in best))


def measure_batch(quick: bool) -> list[tuple[int, float, float, float, float]]:
    """(M, BatchTeam.step, M x Team.step, TeamVectorEnv.step, SuperSuit's vector env step) [us] on ``team_tracking``
    (2 robots, random moves), median of ``BATCH_STEPS`` steps after a reset, best of 3 (1 quick), one thread."""
    reps, n_steps = (1, 10) if quick else (3, BATCH_STEPS)
    return [_batch_row(m, reps, n_steps) for m in BATCH_MS]


def run(quick: bool = False) -> str:
    os.environ.setdefault("RAYON_NUM_THREADS", "1")
    lines = [
        "## Team step (`bench_team`)",
        "",
        __doc__.split("\n\n", 1)[1].strip().replace("\n", " "),
        "",
    ]
    for label, thr in (("always connected (T = -150 dB)", -150.0), ("the paper's T = -55 dB", -55.0)):
        lines += [
            f"{label}:",
            "",
            "| N | station k | team step [us] | N x single step [us] | team / (N x single) |",
            "|---:|---:|---:|---:|---:|",
        ]
        for n, k, team_us, single_us in measure(thr, quick):
            lines.append(f"| {n} | {k} | {team_us:,.0f} | {single_us:,.0f} | {team_us / single_us:.2f} |")
        lines.append("")
    lines += [
        "Many teams in one call (`BatchTeam`, one thread): M teams of `team_tracking` (2 robots, random moves), the "
        "median step of 40 after a reset, best of 3: the bindings (`BatchTeam.step` against M `Team.step` calls from "
        "Python) and the vector envs of training (`commaware.team.vector.TeamVectorEnv` against SuperSuit's "
        "`concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(TeamEnv))`, the same steps).",
        "",
        "| M teams | `BatchTeam.step` [us] | M x `Team.step` [us] | ratio | `TeamVectorEnv.step` [us] | SuperSuit [us] "
        "| ratio |",
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for m, b, loop, native, ref in measure_batch(quick):
        lines.append(
            f"| {m} | {b:,.0f} | {loop:,.0f} | {loop / b:.2f} | {native:,.0f} | {ref:,.0f} | {ref / native:.2f} |"
        )
    lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
