"""Golden rollouts: sha256 digests of seeded episodes of every registered id and the hard presets.

``tests/golden/rollouts.json`` stores, per case, the sha256 of every observation (the float32
bytes), reward and info value (float64 / int64 / bool bytes) of a seeded rollout with fixed
actions. ``tests/test_golden.py`` recomputes them: any change of a number anywhere in the
simulator (channel, predictor, filter, planner, rewards) changes a digest. The core is
bit-identical on every x86-64 CPU (``commaware_core::simd``), so the digests do not depend on the
machine.

After an intended change of the numbers, re-bless (and say why in the commit message)::

    python -m tests.golden --bless      # rewrites tests/golden/rollouts.json
    python -m tests.golden              # checks, prints the cases that differ
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

PATH = Path(__file__).with_name("rollouts.json")
STEPS = 25
SEEDS = (0, 1)


def cases() -> list[dict[str, Any]]:
    """Every id with its default scenario, the hard presets, a discrete and a planner-driven rollout."""
    import commaware

    out: list[dict[str, Any]] = []
    for env_id in commaware.ENV_IDS:
        out.append({"env_id": env_id, "scenario": None, "actions": "fixed"})
    for preset in ("paper_tracking", "tracking_wall", "tracking_orbit"):
        out.append({"env_id": "commaware/TargetTracking-v0", "scenario": preset, "actions": "fixed"})
    out.append({"env_id": "commaware/CommAware-v0", "scenario": "tracking_wall", "actions": "fixed", "discrete": True})
    out.append({"env_id": "commaware/CommAware-v0", "scenario": "paper_tracking", "actions": "planner:tot"})
    out.append({"env_id": "commaware/ChannelLearning-v0", "scenario": None, "actions": "planner:chnl"})
    # The receding-horizon planner (beam search): planner:<objective>:<horizon>:<beam_width>.
    out.append({"env_id": "commaware/TargetTracking-v0", "scenario": "paper_tracking", "actions": "planner:tgt:12:16"})
    out.append({"env_id": "commaware/TargetTracking-v0", "scenario": "tracking_orbit", "actions": "planner:tgt:12:64"})
    out.append({"env_id": "commaware/CommAware-v0", "scenario": "paper_tracking", "actions": "planner:tot:6:16"})
    out.append({"env_id": "commaware/ChannelLearning-v0", "scenario": None, "actions": "planner:chnl:6:16"})
    return out


def name(case: dict[str, Any], seed: int) -> str:
    parts = [case["env_id"], case["scenario"] or "default", case["actions"]]
    if case.get("discrete"):
        parts.append("discrete")
    return "|".join([*parts, f"seed={seed}"])


def _update_info(h: Any, info: dict[str, Any]) -> None:
    for key in sorted(info):
        v = info[key]
        h.update(key.encode())
        if isinstance(v, (bool, np.bool_)):
            h.update(b"\x01" if v else b"\x00")
        elif isinstance(v, (int, np.integer)):
            h.update(np.int64(v).tobytes())
        else:
            h.update(np.float64(v).tobytes())


def digest(case: dict[str, Any], seed: int, steps: int = STEPS) -> str:
    """sha256 of a rollout of ``steps`` steps: reset(seed), then fixed or planner actions."""
    import gymnasium as gym

    kwargs: dict[str, Any] = {"disable_env_checker": True}
    if case["scenario"] is not None:
        kwargs["scenario"] = case["scenario"]
    if case.get("discrete"):
        kwargs["action_type"] = "discrete"
    env = gym.make(case["env_id"], **kwargs).unwrapped
    h = hashlib.sha256()

    def update(obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        for key in sorted(obs):
            h.update(key.encode())
            h.update(np.ascontiguousarray(obs[key]).tobytes())
        _update_info(h, info)

    obs, info = env.reset(seed=seed)
    update(obs, info)
    for t in range(steps):
        if case["actions"].startswith("planner:"):
            objective, *hb = case["actions"].split(":")[1:]
            search = {"horizon": int(hb[0]), "beam_width": int(hb[1])} if hb else {}
            action = env.planner_action(objective, **search)
        elif case.get("discrete"):
            action = np.int64((7 * t + 3 * seed) % env.action_space.n)
        else:  # a fixed, library-independent sequence of actions (no RNG whose stream could change)
            action = np.array([0.9 * math.cos(0.7 * t + seed), 0.9 * math.sin(1.3 * t)], dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        update(obs, info)
        h.update(np.float64(reward).tobytes())
        h.update(bytes([terminated, truncated]))
    env.close()
    return h.hexdigest()


def compute() -> dict[str, str]:
    return {name(c, s): digest(c, s) for c in cases() for s in SEEDS}


def load() -> dict[str, Any]:
    return json.loads(PATH.read_text())
