"""Runs every benchmark section and writes BENCHMARKS.md.

Each module ``benchmarks/bench_*.py`` exposes ``run(quick: bool) -> str`` returning a
markdown section (tables of timings and Rust/numpy ratios measured in the same run) and may
write PNG plots next to BENCHMARKS.md under ``benchmarks/figures/``.

Usage::

    python -m benchmarks.run            # full run, writes BENCHMARKS.md
    python -m benchmarks.run --quick    # fewer repetitions (smoke test)
    python -m benchmarks.run --only prediction
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import os
import pkgutil
import platform
import subprocess
from pathlib import Path

# Single-threaded BLAS unless the caller says otherwise: the comparison is per core, and
# multi-threaded BLAS thrashes on a loaded 2-core machine. Must be set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parent.parent


def machine() -> str:
    """One line describing the machine and software the numbers come from."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import commaware
    import numpy as np

    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout
    except OSError:
        rev = "?"
    return (
        f"{cpu}, {os.cpu_count()} logical cores, Python {platform.python_version()}, numpy {np.__version__}, "
        f"commaware {commaware.__version__} (git {rev.strip() or '?'}), {datetime.date.today().isoformat()}"
    )


def sections() -> list[str]:
    """Names of the benchmark modules, sorted."""
    pkg = Path(__file__).parent
    return sorted(m.name[len("bench_") :] for m in pkgutil.iter_modules([str(pkg)]) if m.name.startswith("bench_"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    parser.add_argument("--only", action="append", default=None, help="run only this section (repeatable)")
    parser.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    args = parser.parse_args()
    names = args.only or sections()
    parts = [
        "# Benchmarks\n",
        "Written by `python -m benchmarks.run` (`make bench` also runs the criterion benches). "
        "Every ratio compares the Rust core with the straightforward numpy implementation "
        "measured in the same run on the same machine; absolute times drift on a shared machine, "
        "ratios much less.\n",
        f"Machine: {machine()}. BLAS threads: {os.environ['OPENBLAS_NUM_THREADS']}.\n",
    ]
    out = Path(args.out)
    # --only replaces its own sections (matched by their '## ' heading) and keeps every other one, and the
    # preamble's machine line (it describes the full run); a section run alone names its own machine.
    kept = split_sections(out.read_text()) if args.only and out.exists() else []
    if kept:
        parts = [out.read_text().split("\n## ", 1)[0].rstrip() + "\n"]
    for name in names:
        mod = importlib.import_module(f"benchmarks.bench_{name}")
        print(f"== {name}", flush=True)
        new = mod.run(quick=args.quick).rstrip() + "\n"
        if args.only:
            new += f"\n*Run alone (`--only {name}`): {machine()}.*\n"
        heading = new.splitlines()[0]
        at = [i for i, (h, _) in enumerate(kept) if h == heading]
        if at:
            kept[at[0]] = (heading, new)
        else:
            kept.append((heading, new))
    from baselines.results import write_text

    write_text(out, "\n".join(parts + [text for _, text in kept]))
    print(f"wrote {out}")


def split_sections(text: str) -> list[tuple[str, str]]:
    """The '## ' sections of a BENCHMARKS.md as (heading line, text), in order (the preamble dropped)."""
    found: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if line.startswith("## "):
            found.append((line, []))
        if found:
            found[-1][1].append(line)
    return [(h, "\n".join(lines).rstrip() + "\n") for h, lines in found]


if __name__ == "__main__":
    main()
