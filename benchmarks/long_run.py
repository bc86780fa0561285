"""Long-run check of the native vector env and the incremental predictor (not a ``bench_*`` section).

1. ``--steps`` calls of ``VectorEnv.step`` (default 10^6, each stepping ``--num-envs`` sub-envs, default 1)
   of the native vector env, with its autoreset every ``max_episode_steps`` (200) and an explicit
   ``reset(seed=...)`` every ``--reset-every`` steps. The resident set size (``/proc/self/status``
   VmRSS) is sampled every ``--sample-every`` steps; the report gives its slope (least squares
   over the samples after the first 10 %, in bytes per 1000 steps) and total growth. Every
   observation, reward and info value must be finite (a NaN is an error).
2. The incremental predictor against a fresh batch fit: ``ChannelPredictor.add`` one by one of
   ``--adds`` measurements vs ``.fit`` on the same data; mean and variance must agree to 1e-8.
3. Near-singular Cholesky appends: two measurements a hair apart, without a nugget (a clear
   error naming ``x``, or a correct result) and with one (a correct result).

Usage::

    python -m benchmarks.long_run                       # the full run, writes benchmarks/long_run.md
    python -m benchmarks.long_run --steps 20000 --adds 300 --out -   # short (CI runs it: tests/test_long_run.py)
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Any

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

from baselines.results import write_text  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def rss_bytes() -> int:
    """Resident set size of this process [bytes] (Linux ``/proc``; 0 elsewhere)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def check_finite(what: str, step: int, value) -> None:
    a = np.asarray(value)
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise AssertionError(f"non-finite {what} at step {step}")


def vector_run(
    steps: int, num_envs: int, num_threads: int, reset_every: int, sample_every: int, env_id: str
) -> dict[str, float]:
    """Steps the native vector env; returns RSS statistics and the throughput."""
    import gymnasium as gym

    venv = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", num_threads=num_threads)
    rng = np.random.default_rng(0)
    venv.reset(seed=0)
    samples: list[tuple[int, int]] = []
    episodes = 0
    t0 = time.perf_counter()
    for t in range(steps):
        if t and t % reset_every == 0:
            obs, info = venv.reset(seed=t)
        actions = rng.uniform(-1.0, 1.0, (num_envs, 2)).astype(np.float32)
        obs, rewards, _terminated, truncated, info = venv.step(actions)
        for key, v in obs.items():
            check_finite(f"obs[{key}]", t, v)
        check_finite("reward", t, rewards)
        for key, v in info.items():
            if key not in ("final_obs", "final_info") and not key.startswith("_"):
                check_finite(f"info[{key}]", t, v)
        episodes += int(np.sum(truncated))
        if t % sample_every == 0 or t == steps - 1:
            samples.append((t + 1, rss_bytes()))
    elapsed = time.perf_counter() - t0
    venv.close()
    x = np.array([s for s, _ in samples], dtype=np.float64)
    y = np.array([r for _, r in samples], dtype=np.float64)
    tail = x >= 0.1 * steps
    slope = float(np.polyfit(x[tail], y[tail], 1)[0]) * 1000.0 if tail.sum() >= 2 else 0.0
    return {
        "steps": steps,
        "env_steps": steps * num_envs,
        "episodes": episodes,
        "seconds": elapsed,
        "rss_start": float(y[0]),
        "rss_after_warmup": float(y[tail][0]) if tail.any() else float(y[0]),
        "rss_end": float(y[-1]),
        "rss_max": float(y.max()),
        "slope_bytes_per_1000_steps": slope,
    }


def incremental_vs_batch(n: int, seed: int = 0) -> float:
    """Max |difference| of mean and variance between n adds and one fit on the same data."""
    import commaware

    rng = np.random.default_rng(seed)
    ws = commaware.Workspace(x=(0.0, 50.0), y=(0.0, 50.0), resolution=0.5)
    truth = commaware.simulate_channel(ws, (30.0, 30.0), commaware.ChannelParams(), seed=seed)
    cells = rng.choice(ws.shape[0] * ws.shape[1], size=n, replace=False)
    X = ws.grid_points()[cells]
    y = truth.snr_db.ravel()[cells]
    Q = rng.uniform(0.0, 50.0, (200, 2))
    inc = commaware.ChannelPredictor((30.0, 30.0), alpha=4.0, beta=10.0)
    inc.fit(X[:3], y[:3])
    for x_i, y_i in zip(X[3:], y[3:], strict=True):
        inc.add(x_i, float(y_i))
    batch = commaware.ChannelPredictor((30.0, 30.0), alpha=4.0, beta=10.0)
    batch.fit(X, y)
    (m1, v1), (m2, v2) = inc.predict(Q), batch.predict(Q)
    return float(max(np.max(np.abs(m1 - m2)), np.max(np.abs(v1 - v2))))


#: The near-singular append case: three measurements, then a 4th of value NEAR_Y appended near the 1st.
NEAR_X = np.array([[1.0, 1.0], [5.0, 2.0], [2.0, 6.0]])
NEAR_Y = np.array([-50.0, -55.0, -52.0])


def near_singular_append(noise_var: float, gap: float) -> tuple[Any, Any, np.ndarray, Exception | None]:
    """Fits NEAR_X, NEAR_Y, then adds a 4th measurement ``gap`` metres from the 1st: ``(pred, ref, x_new, error)``,
    ``ref`` the batch fit of all four (``None`` when ``add`` raised ``error``)."""
    import commaware

    pred = commaware.ChannelPredictor((20.0, 20.0), alpha=4.0, beta=10.0, noise_var=noise_var)
    pred.fit(NEAR_X, NEAR_Y)
    x_new = NEAR_X[0] + [gap, 0.0]
    try:
        pred.add(x_new, -50.5)
    except commaware.InvalidParameterError as e:
        return pred, None, x_new, e
    ref = commaware.ChannelPredictor((20.0, 20.0), alpha=4.0, beta=10.0, noise_var=noise_var)
    ref.fit(np.vstack([NEAR_X, x_new]), np.append(NEAR_Y, -50.5))
    return pred, ref, x_new, None


def near_singular() -> list[str]:
    """Two measurements a hair apart, with and without a nugget: what happens (one line each)."""
    lines = []
    for noise_var in (0.0, 1e-6, 1.0):
        for gap in (1e-12, 1e-6, 1e-3):
            pred, ref, _, e = near_singular_append(noise_var, gap)
            if e is not None:
                assert "x" in str(e) and "duplicate" in str(e), e
                lines.append(f"| {noise_var:g} | {gap:g} | clear error: `{str(e)[:70]}...` |")
                continue
            Q = np.array([[1.0, 1.0], [3.0, 3.0]])
            (m1, v1), (m2, v2) = pred.predict(Q), ref.predict(Q)
            assert np.all(np.isfinite(m1)) and np.all(v1 >= 0.0)
            diff = float(max(np.max(np.abs(m1 - m2)), np.max(np.abs(v1 - v2))))
            lines.append(f"| {noise_var:g} | {gap:g} | accepted; add vs fit differ by {diff:.1e} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.long_run", description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1_000_000, help="VectorEnv.step calls")
    p.add_argument("--num-envs", type=int, default=1)
    p.add_argument("--num-threads", type=int, default=1)
    p.add_argument("--reset-every", type=int, default=10_000)
    p.add_argument("--sample-every", type=int, default=None, help="RSS sample interval (default steps / 200)")
    p.add_argument("--adds", type=int, default=2000, help="incremental adds compared with a batch fit")
    p.add_argument("--env", default="commaware/TargetTracking-v0")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "long_run.md"), help="markdown file, or - for stdout")
    a = p.parse_args(argv)
    import commaware  # registers the ids

    sample_every = a.sample_every or max(1, a.steps // 200)
    r = vector_run(a.steps, a.num_envs, a.num_threads, a.reset_every, sample_every, a.env)
    diff = incremental_vs_batch(a.adds)
    assert diff <= 1e-8, f"incremental vs batch differ by {diff:.3e} after {a.adds} adds"
    sing = near_singular()
    mib = 1024.0 * 1024.0
    md = "\n".join(
        [
            "## Long run (benchmarks/long_run.py)",
            "",
            f"`python -m benchmarks.long_run --steps {a.steps} --num-envs {a.num_envs} --num-threads {a.num_threads}` "
            f"on `{a.env}` (commaware {commaware.__version__}, Python {sys.version.split()[0]}):",
            "",
            "| quantity | value |",
            "|---|---|",
            f"| VectorEnv.step calls | {r['steps']:,} ({r['env_steps']:,} env steps, {a.num_envs} sub-env(s)) |",
            f"| episodes ended (autoreset) | {r['episodes']:,}, plus a reset(seed) every {a.reset_every:,} steps |",
            f"| wall time | {r['seconds']:.0f} s ({r['seconds'] / r['env_steps'] * 1e6:.1f} us per env step) |",
            f"| RSS start / after 10 % / end / max | {r['rss_start'] / mib:.1f} / {r['rss_after_warmup'] / mib:.1f} / "
            f"{r['rss_end'] / mib:.1f} / {r['rss_max'] / mib:.1f} MiB |",
            f"| RSS slope after 10 % (least squares) | {r['slope_bytes_per_1000_steps']:+.1f} bytes per 1000 steps |",
            f"| RSS growth after 10 % | {(r['rss_end'] - r['rss_after_warmup']) / mib:+.2f} MiB |",
            "| non-finite observation, reward or info value | none (checked every step) |",
            f"| incremental `add` x {a.adds} vs batch `fit` (max abs diff of mean, var) | {diff:.1e} (limit 1e-8) |",
            "",
            "Near-singular Cholesky appends (a 4th measurement `gap` metres from the 1st; alpha 4, beta 10):",
            "",
            "| noise_var | gap [m] | result |",
            "|---|---|---|",
            *sing,
            "",
        ]
    )
    if a.out == "-":
        print(md)
    else:
        write_text(a.out, md)
        print(md)
        print(f"wrote {a.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
