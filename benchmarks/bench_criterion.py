"""The Rust criterion benches (`cargo bench -p commaware-core`), run now, as one table of medians.

Criterion writes ``target/criterion/**/new/{benchmark,estimates}.json``; this section runs the benches
and reads every benchmark's id and median back, so the table always comes from the run that wrote it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def fmt(ns: float) -> str:
    if ns >= 1e6:
        return f"{ns / 1e6:,.2f} ms"
    if ns >= 1e3:
        return f"{ns / 1e3:,.1f} us"
    return f"{ns:,.0f} ns"


def run(quick: bool = False) -> str:
    out_dir = ROOT / "target" / "criterion"
    shutil.rmtree(out_dir, ignore_errors=True)  # only this run's benches in the table
    args = ["cargo", "bench", "-p", "commaware-core", "--", "--noplot"]
    if quick:
        args += ["--warm-up-time", "0.2", "--measurement-time", "0.5"]
    # The batch bench sets its own thread counts; the others are single calls on the calling thread.
    subprocess.run(args, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, env=dict(os.environ))
    rows = []
    for meta in sorted(out_dir.glob("**/new/benchmark.json")):
        est = json.loads((meta.parent / "estimates.json").read_text())
        rows.append((json.loads(meta.read_text())["full_id"], est["median"]["point_estimate"]))
    lines = [
        "## Criterion (Rust only)\n",
        "`cargo bench -p commaware-core` (also `make bench`), run by this script: the median of each "
        "benchmark (criterion's estimate). `sim_step_k*` is one `Sim::step` of `paper_tracking` at k "
        "measurements, `batch4_step_threads*` one step of 4 sub-envs on 1 or 2 threads, `prediction/add` one "
        "`ChannelPredictor::add` with an M-cell belief grid, `horizon/<objective>_<preset>/H12_B<B>` one beam-search "
        "decision at each of 4 states of a real episode (the sum of the 4).\n",
        "| benchmark | median |",
        "|---|---:|",
    ]
    lines += [f"| `{name}` | {fmt(ns)} |" for name, ns in rows]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
