"""``python -m tests.golden [--bless]``: check the golden rollouts, or rewrite them (see the package docs)."""

from __future__ import annotations

import argparse
import json
import sys

from baselines.results import write_text
from tests import golden


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.golden", description=__doc__)
    parser.add_argument("--bless", action="store_true", help="rewrite tests/golden/rollouts.json from this build")
    args = parser.parse_args()
    now = golden.compute()
    if args.bless:
        doc = {
            "about": "sha256 of seeded rollouts (tests/golden/__init__.py); re-bless: python -m tests.golden --bless",
            "steps": golden.STEPS,
            "rollouts": now,
        }
        write_text(golden.PATH, json.dumps(doc, indent=2, sort_keys=True) + "\n")  # atomically
        print(f"blessed {len(now)} rollouts into {golden.PATH}")
        return 0
    stored = golden.load()["rollouts"]
    bad = sorted(k for k in set(now) | set(stored) if now.get(k) != stored.get(k))
    for k in bad:
        print(f"differs: {k}\n  stored {stored.get(k)}\n  now    {now.get(k)}")
    print(f"{len(now) - len(bad)} of {len(now)} rollouts match")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
