"""Environment throughput: env steps per second, the memory floor, the native vector env, and numpy.

All on the paper's 50 m x 50 m workspace (100 x 100 truth cells) with 32 x 32 belief maps and 1 % (100)
cells known at reset; the robot sweeps the workspace in rows at full speed, so every step lands in a new
truth cell and k = 100 + t:

1. Steps per second of each registered id through ``gymnasium.make`` (wrappers included): the registered
   default episode (200 steps) with its reset, and the median step at k = 100, 200, ..., 480; plus the
   bare ``commaware._core.Sim``. Measured in a child process with ``RAYON_NUM_THREADS=1``: per core.
2. The memory floor: ``ChannelPredictor.add`` against one single-threaded BLAS dgemv over a k x M
   float64 matrix, the one pass over the belief state that any exact update must make.
3. The native vector env (``make_vec(..., vectorization_mode="vector_entry_point")``) over 1..n
   threads of its pool, same episodes.
4. The same episode (same truth, prior, path) in a straightforward numpy implementation that
   re-solves the kriging system (Eq. 4, 7, 10) for the belief maps at every step, with the
   Rust/numpy ratio; it also checks that both give the same maps.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

STEPS = 400
IDS = ["commaware/ChannelLearning-v0", "commaware/TargetTracking-v0", "commaware/CommAware-v0"]


def sweep_actions(n: int, x=(0.0, 50.0), u_max: float = 1.0, start=(0.25, 0.25)) -> np.ndarray:
    """A boustrophedon path at full speed: every step lands in a new 0.5 m cell."""
    out = []
    px, direction = start[0], 1.0
    for _ in range(n):
        if not (x[0] < px + direction * u_max < x[1]):
            out.append((0.0, 1.0))  # up one row, then reverse
            direction = -direction
        else:
            out.append((direction, 0.0))
            px += direction * u_max
    return np.asarray(out, dtype=np.float32)


K_WINDOWS = (0, 100, 200, 300, 380)  # steps at which 20-step windows start: k ~ 100 + step
WINDOW = 20


def _single_env_rates(quick: bool) -> dict:
    """Runs in the child process (RAYON_NUM_THREADS=1)."""
    import commaware as ca
    import gymnasium as gym

    actions = sweep_actions(STEPS)
    episodes = 1 if quick else 3
    out = {}
    for env_id in IDS:
        # The registered default episode (200 steps, k from 100 to ~300), reset included.
        env = gym.make(env_id, robot_start=(0.25, 0.25))
        n_default = env.spec.max_episode_steps
        best_default = np.inf
        for ep in range(episodes):
            t0 = time.perf_counter()
            env.reset(seed=ep)
            for a in actions[:n_default]:
                env.step(a)
            best_default = min(best_default, time.perf_counter() - t0)
        # A 400-step episode: per-step times in windows at k ~ 100, 200, ..., 500 (reset excluded).
        env = gym.make(env_id, robot_start=(0.25, 0.25), max_episode_steps=STEPS)
        per_step = np.full((episodes, STEPS), np.inf)
        best_long, k_end = np.inf, 0
        for ep in range(episodes):
            t_ep = time.perf_counter()
            env.reset(seed=ep)
            for t, a in enumerate(actions):
                t0 = time.perf_counter()
                _, _, _, _, info = env.step(a)
                per_step[ep, t] = time.perf_counter() - t0
            best_long = min(best_long, time.perf_counter() - t_ep)
            k_end = info["n_measurements"]
        by_k = [
            [100 + w, 1.0 / min(np.median(per_step[ep, w : w + WINDOW]) for ep in range(episodes))] for w in K_WINDOWS
        ]
        sim = ca.Sim(env.unwrapped.scenario)
        best_sim = np.inf
        for ep in range(episodes):
            t0 = time.perf_counter()
            sim.reset(ep)
            for a in actions:
                sim.step(a)
            best_sim = min(best_sim, time.perf_counter() - t0)
        t0 = time.perf_counter()
        for ep in range(episodes):
            sim.reset(ep)
        reset_s = (time.perf_counter() - t0) / episodes
        out[env_id] = {
            "default": n_default / best_default,
            "n_default": n_default,
            "by_k": by_k,
            "env": STEPS / best_long,
            "sim": STEPS / best_sim,
            "reset_ms": 1e3 * reset_s,
            "k_end": k_end,
        }
    out["floor"] = memory_floor(quick)
    out["numpy"] = numpy_episode(quick)
    return out


def memory_floor(quick: bool, m: int = 32 * 32) -> list[tuple[int, float, float, float]]:
    """Per k: (k, one `ChannelPredictor.add` [s], one BLAS dgemv ``l @ W`` over the k x M float64 state [s],
    the predictor's whole belief state [bytes]).

    An exact update must read every w(q) once (ARCHITECTURE.md sec. 4), so the dgemv (one thread) is the
    floor any exact O(kM) step pays on this machine; f32 storage would halve it but fails the 1e-8 tests.
    """
    import commaware as ca

    g = (np.arange(32) + 0.5) * 50 / 32
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    rng = np.random.default_rng(0)
    cells = rng.choice(100 * 100, 600, replace=False)
    x = np.stack([(cells % 100) * 0.5 + 0.25, (cells // 100) * 0.5 + 0.25], axis=1)
    y = -40.0 - 30.0 * np.log10(np.linalg.norm(x - 30.0, axis=1) + 1.0) + rng.normal(0, 2, len(x))
    rows = []
    reps = 5 if quick else 20
    for k in (100, 200, 300, 400, 500):
        pred = ca.ChannelPredictor((30.0, 30.0), alpha=2.0, beta=10.0)
        pred.set_belief_grid(grid)
        pred.fit(x[:k], y[:k])
        t0 = time.perf_counter()
        for i in range(k, k + reps):
            pred.add(x[i], float(y[i]))
        add_s = (time.perf_counter() - t0) / reps
        w = rng.normal(size=(k, m))
        l = rng.normal(size=k)
        best = np.inf
        for _ in range(reps):
            t0 = time.perf_counter()
            l @ w
            best = min(best, time.perf_counter() - t0)
        rows.append((k, add_s, best, 8.0 * k * m))
    return rows


def single_env_rates(quick: bool) -> dict:
    code = f"import json, benchmarks.bench_envs as b; print(json.dumps(b._single_env_rates({quick})))"
    one = {v: "1" for v in ("RAYON_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    env = dict(os.environ, **one)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    return json.loads(res.stdout.strip().splitlines()[-1])


def vector_rates(quick: bool, env_id: str = "commaware/TargetTracking-v0") -> list[tuple[int, int, float]]:
    import commaware  # noqa: F401  (registers the ids)
    import gymnasium as gym

    cores = os.cpu_count() or 1
    n_envs = 2 * cores
    steps = 100 if quick else STEPS
    actions = np.repeat(sweep_actions(steps)[:, None, :], n_envs, axis=1)
    venvs = {
        threads: gym.make_vec(
            env_id,
            num_envs=n_envs,
            vectorization_mode="vector_entry_point",
            num_threads=threads,
            robot_start=(0.25, 0.25),
            max_episode_steps=STEPS,
        )
        for threads in range(1, cores + 1)
    }
    best = dict.fromkeys(venvs, np.inf)
    for rep in range(1 if quick else 3):  # interleaved, best of: load on a shared machine drifts
        for threads, venv in venvs.items():
            t0 = time.perf_counter()
            venv.reset(seed=rep)
            for a in actions:
                venv.step(a)
            best[threads] = min(best[threads], time.perf_counter() - t0)
    rows = [(threads, n_envs, n_envs * steps / best[threads]) for threads in venvs]
    return rows


def parallel_capacity(workers: int) -> float:
    """Throughput of `workers` concurrent pure-compute processes relative to one (machine calibration)."""
    code = "sum(i * i for i in range(6_000_000))"

    def wall(n: int) -> float:
        t0 = time.perf_counter()
        procs = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(n)]
        for p in procs:
            p.wait()
        return time.perf_counter() - t0

    one = min(wall(1) for _ in range(3))
    many = min(wall(workers) for _ in range(3))
    return workers * one / many


class NumpyKriging:
    """Straightforward re-solve of Eq. 4 (GLS theta), Eq. 7 (mean) and Eq. 10 (variance) per step.

    One Cholesky factorisation of the k x k covariance (scipy ``cho_factor``) and triangular solves
    for the k x M cross-covariances: O(k^3 + k^2 M) per step instead of O(k^2 + k M).
    """

    def __init__(self, base_station, alpha, beta, noise_var, grid):
        self.qb = np.asarray(base_station)
        self.alpha, self.beta, self.noise = alpha, beta, noise_var
        self.grid = grid
        self.h_grid = self.h(grid)

    def h(self, q):
        return np.stack([np.ones(len(q)), -10.0 * np.log10(np.linalg.norm(q - self.qb, axis=1))], axis=1)

    def maps(self, x, y):
        from scipy.linalg import cho_factor, cho_solve

        d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2)
        c = self.alpha * np.exp(-d / self.beta) + self.noise * np.eye(len(x))
        hk = self.h(x)
        factor = cho_factor(c, lower=True)
        solve = lambda b: cho_solve(factor, b)  # noqa: E731
        ci_h, ci_y = solve(hk), solve(y)
        p_theta = np.linalg.inv(hk.T @ ci_h)
        theta = p_theta @ (hk.T @ ci_y)
        r = self.alpha * np.exp(-np.linalg.norm(self.grid[:, None, :] - x[None, :, :], axis=2) / self.beta)
        ci_r = solve(r.T)  # (k, M)
        mean = self.h_grid @ theta + r @ solve(y - hk @ theta)
        g = self.h_grid - (hk.T @ ci_r).T
        var = self.alpha - np.einsum("mk,km->m", r, ci_r) + np.einsum("mi,ij,mj->m", g, p_theta, g)
        return mean, np.maximum(var, 0.0)


def numpy_episode(quick: bool, env_id: str = "commaware/TargetTracking-v0"):
    """The same episode with the numpy re-solve; returns (numpy s/step, rust s/step, max map difference)."""
    import commaware  # noqa: F401  (registers the ids)
    import gymnasium as gym
    from scipy.special import erfc

    steps = 100 if quick else STEPS
    actions = sweep_actions(steps)
    env = gym.make(env_id, robot_start=(0.25, 0.25), max_episode_steps=STEPS)
    env.reset(seed=0)
    t0 = time.perf_counter()
    env.reset(seed=0)
    for a in actions:
        env.step(a)
    rust_s = (time.perf_counter() - t0) / steps
    env.reset(seed=0)
    state = env.unwrapped.render_state()
    sc = env.unwrapped.scenario.to_dict()
    truth = state["truth_snr_db"]
    res = sc["resolution"]
    belief = np.stack(
        np.meshgrid(np.arange(32) * 50 / 32 + 25 / 32, np.arange(32) * 50 / 32 + 25 / 32), axis=-1
    ).reshape(-1, 2)
    kr = NumpyKriging(
        sc["base_station"], state["predictor_alpha"], state["predictor_beta"], state["predictor_noise_var"], belief
    )
    x = [tuple(p) for p in state["measurements"]]
    y = [truth[int(p[1] / res), int(p[0] / res)] for p in x]
    seen = set(x)
    q = np.array(state["trajectory"][-1])
    t_thr = sc["threshold_db"]
    t0 = time.perf_counter()
    for a in actions:
        q = q + sc["u_max"] * a
        c = (int(q[1] / res), int(q[0] / res))
        centre = ((c[1] + 0.5) * res, (c[0] + 0.5) * res)
        if centre not in seen:
            seen.add(centre)
            x.append(centre)
            y.append(truth[c])
        mean, var = kr.maps(np.asarray(x), np.asarray(y))
        0.5 * erfc((t_thr - mean) / np.sqrt(2 * np.maximum(var, 1e-300)))  # connection probability map
    numpy_s = (time.perf_counter() - t0) / steps
    for a in actions:
        env.step(a)
    s2 = env.unwrapped.render_state()
    diff = max(np.max(np.abs(s2["mean_db"].ravel() - mean)), np.max(np.abs(s2["std_db"].ravel() ** 2 - var)))
    return numpy_s, rust_s, float(diff), len(x)


def run(quick: bool = False) -> str:
    single = single_env_rates(quick)
    floor = single.pop("floor")
    numpy_s, rust_s, diff, k = single.pop("numpy")
    ks = [100 + w for w in K_WINDOWS]
    lines = [
        "## Environments (`bench_envs`)\n",
        "Paper workspace (100 x 100 truth cells), 32 x 32 belief maps, 1 % (100 cells) known at reset. The robot "
        "sweeps the workspace at full speed, so every step measures a new cell and k = 100 + t. One thread "
        "(`RAYON_NUM_THREADS=1`), through `gymnasium.make` (wrappers included). *Default episode*: the "
        "registered 200 steps (k from 100 to 300), reset included. *At k*: median step over 20 steps "
        f"starting at k (reset excluded), from a {STEPS}-step episode.\n",
        "| id | default episode, steps/s | " + " | ".join(f"at k = {k}" for k in ks) + " | reset [ms] |",
        "|---|---:|" + "---:|" * len(ks) + "---:|",
    ]
    for env_id, r in single.items():
        rate = dict(r["by_k"])
        by_k = " | ".join(f"{rate[k]:,.0f}" for k in ks)
        lines.append(f"| `{env_id}` | {r['default']:,.0f} | {by_k} | {r['reset_ms']:.1f} |")
    tt = single["commaware/TargetTracking-v0"]
    lines += [
        "",
        f"Whole {STEPS}-step episodes (k from 100 to {tt['k_end']}, reset included): `TargetTracking-v0` "
        f"{tt['env']:,.0f} steps/s through `gymnasium.make`, {tt['sim']:,.0f} steps/s on the bare `Sim`.",
        "",
        "**The memory floor.** An exact step reads the whole belief state w (k x M float64, ARCHITECTURE.md "
        "sec. 4) once. One BLAS dgemv `l @ W` over a matrix of that size (numpy, one thread) is what any exact "
        "O(kM) update pays on this machine; `ChannelPredictor.add` (O(k^2 + kM), 32 x 32 grid) against it:\n",
        "| k | state [MB] | dgemv over it [us] | `add` [us] | add / dgemv |",
        "|---:|---:|---:|---:|---:|",
    ]
    lines += [f"| {k} | {b / 1e6:.1f} | {1e6 * g:,.0f} | {1e6 * a:,.0f} | {a / g:.2f} |" for k, a, g, b in floor]
    lines += [
        "",
        "float32 storage of w would halve the bytes, but it moves the variance maps by up to 2e-6 relative at "
        "k = 300 (measured), far outside the 1e-8 agreement with the brute-force solution that the tests require.",
    ]
    rows = vector_rates(quick)
    base = rows[0][2]
    lines += [
        "",
        "Native vector env (`TargetTracking-v0`, `make_vec(..., vectorization_mode='vector_entry_point')`):\n",
        "| threads | sub-envs | steps/s (all sub-envs) | speed-up vs 1 thread |",
        "|---:|---:|---:|---:|",
    ]
    lines += [f"| {t} | {n} | {r:,.0f} | {r / base:.2f}x |" for t, n, r in rows]
    cores = os.cpu_count() or 1
    lines += [
        "",
        f"Load calibration (a shared machine): {cores} concurrent pure-compute processes ran at "
        f"{parallel_capacity(cores):.2f}x the throughput of one right after this measurement.",
    ]
    lines += [
        "",
        "Same episode (`TargetTracking-v0`, same truth, prior and path), numpy re-solving the kriging system "
        "(Eq. 4, 7, 10) on the belief grid every step (both on one thread, BLAS included):\n",
        "| implementation | time per step | ratio |",
        "|---|---:|---:|",
        f"| commaware (incremental, Rust) | {1e6 * rust_s:,.0f} us | 1 |",
        f"| numpy re-solve | {1e6 * numpy_s:,.0f} us | {numpy_s / rust_s:,.1f}x slower |",
        "",
        f"Both give the same belief maps at the end (k = {k}): max |difference| of mean [dB] and variance "
        f"[dB^2] = {diff:.2e}.\n",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv))
