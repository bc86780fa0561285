"""Determinism beyond tests/test_envs.py and tests/test_vector.py: the same seed gives bit-identical
episodes whatever the process, RAYON_NUM_THREADS, the vector env's ``num_threads`` and its batch
size (sub-env i of a batch of 2 equals sub-env i of a batch of 5, autoresets included)."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest

from tests import golden, test_envs

SMALL = {**test_envs.SMALL, "max_episode_steps": 7}  # several autoresets in a short run

CHILD = r"""
import hashlib, json, sys
import gymnasium as gym, numpy as np
import commaware
from tests import golden
out = {}
case = {"env_id": "commaware/CommAware-v0", "scenario": "tracking_wall", "actions": "planner:tot"}
out["single"] = golden.digest(case, 3, steps=12)
kw = json.loads(sys.argv[1])
venv = gym.make_vec("commaware/TargetTracking-v0", num_envs=3, vectorization_mode="vector_entry_point", **kw)
h = hashlib.sha256()
obs, _ = venv.reset(seed=5)
for t in range(20):
    obs, r, term, trunc, info = venv.step(np.tile(np.float32([np.cos(t), np.sin(2 * t)]), (3, 1)))
    for k in sorted(obs):
        h.update(obs[k].tobytes())
    h.update(r.tobytes())
out["vector"] = h.hexdigest()
print(json.dumps(out))
"""


def run_child(rayon_threads: int, **kwargs) -> dict[str, str]:
    env = {**os.environ, "RAYON_NUM_THREADS": str(rayon_threads)}
    env["PYTHONPATH"] = os.pathsep.join([os.getcwd(), *sys.path])
    res = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(kwargs)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=True,
    )
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_bit_identical_across_processes_and_rayon_thread_counts():
    small = {k: v for k, v in SMALL.items() if k != "max_episode_steps"}
    one = run_child(1, max_episode_steps=7, **small)
    two = run_child(2, max_episode_steps=7, **small)
    # num_threads of the vector env's own pool, in a third process
    three = run_child(2, num_threads=3, max_episode_steps=7, **small)
    assert one == two == three
    case = {"env_id": "commaware/CommAware-v0", "scenario": "tracking_wall", "actions": "planner:tot"}
    assert one["single"] == golden.digest(case, 3, steps=12)  # and equal to this process


def sub_env_trace(num_envs: int, index: int, steps: int, action_type: str) -> str:
    venv = gym.make_vec(
        "commaware/CommAware-v0",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        action_type=action_type,
        **SMALL,
    )
    h = hashlib.sha256()
    obs, info = venv.reset(seed=100)
    for t in range(steps):
        if action_type == "discrete":
            a = np.array([(3 * t + 1) % venv.single_action_space.n] * num_envs)
        else:
            a = np.tile(np.float32([np.cos(0.3 * t), np.sin(0.5 * t)]), (num_envs, 1))
        a[np.arange(num_envs) != index] = 0  # the others stay: they must not influence sub-env `index`
        obs, r, _term, trunc, info = venv.step(a)
        for k in sorted(obs):
            h.update(obs[k][index].tobytes())
        h.update(np.float64(r[index]).tobytes())
        h.update(bytes([bool(trunc[index])]))
        for k in sorted(k for k in info if not k.startswith("_") and k not in ("final_obs", "final_info")):
            h.update(np.asarray(info[k][index]).tobytes())
        if "final_obs" in info and info["_final_obs"][index]:
            for k in sorted(info["final_obs"][index]):
                h.update(info["final_obs"][index][k].tobytes())
    venv.close()
    return h.hexdigest()


@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
def test_a_sub_env_does_not_depend_on_the_batch_size(action_type):
    assert sub_env_trace(2, 1, 20, action_type) == sub_env_trace(5, 1, 20, action_type)
    assert sub_env_trace(1, 0, 20, action_type) == sub_env_trace(5, 0, 20, action_type)
