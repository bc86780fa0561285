"""The receding-horizon (non-myopic) planner: decision time against the greedy planner, in the environment.

``TargetTracking-v0`` (default ``paper_tracking`` and ``tracking_wall``): 200-step episodes driven by the planner
itself (objective ``tgt``), seeds 10000.., the time of each ``planner_action`` call (the Python call included),
median and 90th percentile over every decision, with k growing from 100 to ~300 along the episode. The greedy
planner (horizon 1) evaluates 65 candidates plus up to 64 refinement probes; the beam search
``n_candidates + B (H - 1) (n_headings + 1)`` step values.

The third table is the batch of a training run: the planner's action of each of 16 sub-envs of a native vector
env (the ``nonmyopic`` defaults of H and B), as one ``planner_actions`` call on the batch's threads against
``planner_action(i)`` called per sub-env from Python (in a loop, or on a 2-thread pool as the residual wrappers of
``train/`` do).

The second table times H = 12 with B = 16, 64 and 256 at the same states (interleaved), the ratio that the
frontier study (``benchmarks/frontier.py``) needs. ``--beams`` prints that table alone.

``--value PATH`` prints the cost of a learned leaf value (:mod:`baselines.leaf_value`, ``random``: an untrained
MLP of 14-32-32-1) at the same states: H 12, B 16 without it, with it evaluated in Rust (``planner_action(...,
value=V)``), with it evaluated in Python as one torch batch over the final paths (``planner_leaves`` + torch +
argmax: the other design), and H 12, B 64 without it.

Usage: ``python -m benchmarks.bench_horizon [--quick] [--beams] [--value PATH]`` (prints the section).
"""

from __future__ import annotations

import sys
import time
from typing import Any

import commaware
import numpy as np

#: The nonmyopic planner's defaults (H, B), from the Rust core.
DEFAULT = (commaware.NONMYOPIC_HORIZON, commaware.NONMYOPIC_BEAM_WIDTH)
CONFIGS = [(1, 1), (6, 8), DEFAULT, (20, 32)]


def decision_times(scenario: str, horizon: int, beam: int, episodes: int) -> np.ndarray:
    import gymnasium as gym

    env = gym.make("commaware/TargetTracking-v0", scenario=scenario)
    times = []
    for seed in range(10000, 10000 + episodes):
        env.reset(seed=seed)
        for _ in range(200):
            t0 = time.perf_counter()
            action = env.unwrapped.planner_action("tgt", horizon=horizon, beam_width=beam)
            times.append(time.perf_counter() - t0)
            env.step(action)
    return np.array(times) * 1e3


#: The beams of the frontier's question (issue 18): H = 12 and B = 16 (the default), 64, 256.
BEAMS = [(12, 16), (12, 64), (12, 256)]


def interleaved_times(scenario: str, episodes: int, every: int) -> dict[tuple[int, int], np.ndarray]:
    """ms per decision of each of ``BEAMS`` at the same states: episodes driven by the default planner, and at
    every ``every``-th step one decision of each (H, B) in turn (the order rotating), so the ratios share states
    and machine load."""
    import gymnasium as gym

    env = gym.make("commaware/TargetTracking-v0", scenario=scenario)
    times: dict[tuple[int, int], list[float]] = {hb: [] for hb in BEAMS}
    n = 0
    for seed in range(10000, 10000 + episodes):
        env.reset(seed=seed)
        for t in range(200):
            if t % every == 0:
                for hb in BEAMS[n % len(BEAMS) :] + BEAMS[: n % len(BEAMS)]:
                    t0 = time.perf_counter()
                    env.unwrapped.planner_action("tgt", horizon=hb[0], beam_width=hb[1])
                    times[hb].append(time.perf_counter() - t0)
                n += 1
            env.step(env.unwrapped.planner_action("tgt", horizon=DEFAULT[0], beam_width=DEFAULT[1]))
    return {hb: np.array(v) * 1e3 for hb, v in times.items()}


def interleaved_table(episodes: int, every: int) -> list[str]:
    lines = [
        f"\nWide beams at the same states ({episodes} episodes driven by the default planner, one decision of each "
        f"(H, B) in turn at every {every}th step; ms per decision including the Python call):\n",
        "| scenario | H | B | median [ms] | p90 [ms] | vs B 16 (median) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for scenario in ("paper_tracking", "tracking_orbit"):
        t = interleaved_times(scenario, episodes, every)
        base = float(np.median(t[BEAMS[0]]))
        for (h, b), v in t.items():
            med = float(np.median(v))
            lines.append(f"| {scenario} | {h} | {b} | {med:.2f} | {np.percentile(v, 90):.2f} | {med / base:.1f}x |")
    return lines


def _value(
    path: str,
) -> tuple[commaware.LeafValue, list[np.ndarray], list[np.ndarray], np.ndarray, np.ndarray, float, float]:
    """The value of ``path`` (``random``: an untrained 14-32-32-1 MLP) and its numbers (weights, biases, mean,
    std, out_scale, out_offset)."""
    import json

    from baselines.leaf_value import load_value, value_path

    if path == "random":
        rng = np.random.default_rng(0)
        dims = [len(commaware.LEAF_FEATURES), 32, 32, 1]
        w = [rng.normal(size=(dims[i + 1], dims[i])) / np.sqrt(dims[i]) for i in range(3)]
        b = [np.zeros(dims[i + 1]) for i in range(3)]
        mean, std, scale, offset = np.zeros(dims[0]), np.ones(dims[0]), -0.1, 0.0
        return commaware.LeafValue(w, b, mean, std, scale, offset), w, b, mean, std, scale, offset
    d = json.loads(value_path(path).read_text())
    w = [np.asarray(layer["weight"]) for layer in d["layers"]]
    b = [np.asarray(layer["bias"]) for layer in d["layers"]]
    mean, std = np.asarray(d["feature_mean"]), np.asarray(d["feature_std"])
    return load_value(path), w, b, mean, std, float(d["out_scale"]), float(d["out_offset"])


def value_table(path: str, episodes: int, every: int) -> list[str]:
    """ms per decision with and without the leaf value of ``path`` at the same states (interleaved, the order
    rotating; episodes of paper_tracking driven by the default planner)."""
    import gymnasium as gym
    import torch

    torch.set_num_threads(1)
    value, w, b, mean, std, scale, offset = _value(path)
    layers: list[torch.nn.Module] = []
    for i, (wi, bi) in enumerate(zip(w, b, strict=True)):
        lin = torch.nn.Linear(wi.shape[1], wi.shape[0], dtype=torch.float64)
        with torch.no_grad():
            lin.weight.copy_(torch.from_numpy(wi))
            lin.bias.copy_(torch.from_numpy(bi))
        layers += [lin] + ([torch.nn.Tanh()] if i < len(w) - 1 else [])
    net = torch.nn.Sequential(*layers)
    t_mean, t_std = torch.from_numpy(mean), torch.from_numpy(std)
    env = gym.make("commaware/TargetTracking-v0", scenario="paper_tracking")
    sim = env.unwrapped
    h, bw = DEFAULT

    def torch_choice() -> Any:
        d = sim.planner_leaves("tgt", None, h, bw)
        with torch.no_grad():
            v = offset + scale * net((torch.from_numpy(d["features"]) - t_mean) / t_std)[:, 0].numpy()
        return d["actions"][int(np.argmax(d["values"] + v))]

    calls = {
        "H 12, B 16, no value": lambda: sim.planner_action("tgt", horizon=h, beam_width=bw),
        "H 12, B 16 + value in Rust": lambda: sim.planner_action("tgt", horizon=h, beam_width=bw, value=value),
        "H 12, B 16 + value in torch (one batch)": torch_choice,
        "H 12, B 64, no value": lambda: sim.planner_action("tgt", horizon=h, beam_width=64),
    }
    names = list(calls)
    times: dict[str, list[float]] = {k: [] for k in names}
    n = 0
    for seed in range(10000, 10000 + episodes):
        env.reset(seed=seed)
        for t in range(200):
            if t % every == 0:
                for k in names[n % len(names) :] + names[: n % len(names)]:
                    t0 = time.perf_counter()
                    calls[k]()
                    times[k].append(time.perf_counter() - t0)
                n += 1
            env.step(sim.planner_action("tgt", horizon=h, beam_width=bw))
    base = float(np.median(times[names[0]]))
    lines = [
        f"\nA learned leaf value ({path}; shapes {value.shapes}) at the same states ({episodes} paper_tracking "
        f"episodes driven by the default planner, one decision of each search in turn every {every} steps; ms per "
        "decision including the Python call):\n",
        "| search | median [ms] | mean [ms] | p90 [ms] | vs no value (median) |",
        "|---|---:|---:|---:|---:|",
    ]
    for k in names:
        v = np.array(times[k]) * 1e3
        med = float(np.median(v))
        lines.append(f"| {k} | {med:.2f} | {v.mean():.2f} | {np.percentile(v, 90):.2f} | {med / base / 1e3:.2f}x |")
    return lines


def batch_times(threads: int, mode: str, steps: int, n: int = 16) -> float:
    """ms per batch of ``n`` planner actions (H, B = ``DEFAULT``) along ``steps`` random steps of ``n`` sub-envs."""
    from concurrent.futures import ThreadPoolExecutor

    import gymnasium as gym

    venv = gym.make_vec(
        "commaware/TargetTracking-v0", num_envs=n, vectorization_mode="vector_entry_point", num_threads=threads
    )
    venv.action_space.seed(0)
    venv.reset(seed=10000)
    batch = venv.unwrapped._batch
    pool = ThreadPoolExecutor(threads) if mode == "pool" else None

    def one(i: int) -> np.ndarray:
        return np.asarray(batch.planner_action(i, "tgt", None, *DEFAULT))

    total = 0.0
    for _ in range(steps):
        t0 = time.perf_counter()
        if mode == "batched":
            batch.planner_actions("tgt", None, *DEFAULT)
        elif pool is not None:
            list(pool.map(one, range(n)))
        else:
            [one(i) for i in range(n)]
        total += time.perf_counter() - t0
        venv.step(venv.action_space.sample())
    if pool is not None:
        pool.shutdown()
    venv.close()
    return total / steps * 1e3


def run(quick: bool) -> str:
    episodes = 1 if quick else 5
    lines = [
        "## Receding-horizon planner (`bench_horizon`)\n",
        f'`planner_action("tgt", horizon=H, beam_width=B)` in `TargetTracking-v0`, {episodes} planner-driven '
        "200-step episodes per row (k = 100 -> ~300 measurements), ms per decision including the Python call. "
        f"H = 1 is the greedy planner (with its refinement). Default of the `nonmyopic` baseline: H = {DEFAULT[0]}, "
        f"B = {DEFAULT[1]}.\n",
        "| scenario | H | B | median [ms] | p90 [ms] | vs greedy (median) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for scenario in ("paper_tracking", "tracking_wall"):
        base = None
        for h, b in CONFIGS:
            t = decision_times(scenario, h, b, episodes)
            med = float(np.median(t))
            base = base or med
            lines.append(f"| {scenario} | {h} | {b} | {med:.2f} | {np.percentile(t, 90):.2f} | {med / base:.1f}x |")
    lines += interleaved_table(1 if quick else 3, 10 if quick else 4)
    steps = 10 if quick else 60
    lines += [
        f"\nA batch of 16 sub-envs (paper_tracking, H = {DEFAULT[0]}, B = {DEFAULT[1]}), ms per batch of 16 actions "
        f"over {steps} random steps (k from 100 up), every variant in this run:\n",
        "| call | threads | ms per batch | vs Python loop |",
        "|---|---:|---:|---:|",
    ]
    rows = [("`planner_action(i)`, Python loop", 1, "loop"), ("`planner_action(i)`, Python thread pool", 2, "pool")]
    rows += [("`planner_actions()`, one call", t, "batched") for t in (1, 2)]
    base = None
    for name, threads, mode in rows:
        ms = batch_times(threads, mode, steps)
        base = base or ms
        lines.append(f"| {name} | {threads} | {ms:.2f} | {base / ms:.2f}x |")
    lines.append("\nReproduce: `python -m benchmarks.run --only horizon`.")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if "--value" in sys.argv:
        path = sys.argv[sys.argv.index("--value") + 1]
        print("\n".join(value_table(path, 1 if "--quick" in sys.argv else 3, 10 if "--quick" in sys.argv else 2)))
    elif "--beams" in sys.argv:
        print("\n".join(interleaved_table(1 if "--quick" in sys.argv else 3, 10 if "--quick" in sys.argv else 4)))
    else:
        print(run(quick="--quick" in sys.argv))
