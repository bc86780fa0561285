"""Fork safety (issue 10): every object works in a forked child, with any start method.

Threads do not survive ``fork``: a thread pool started in the parent is dead in the child,
and a child that waits on it hangs. Single envs, the predictor and the planners therefore
compute on the calling thread (no rayon global pool), and ``BatchSim`` starts its own pool in
each process on first use (docs/design.md, vector env and threads). Each scenario runs in a fresh interpreter
under a hard timeout, so a regression fails instead of hanging the test run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import commaware
import pytest

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 120

# Python 3.12+ warns (DeprecationWarning) when forking a process that has threads (numpy's
# BLAS pool counts); that is not what these tests check, so the scripts silence it.
PREAMBLE = """
import os, sys, warnings
warnings.filterwarnings("ignore", message=r".*fork\\(\\)", category=DeprecationWarning)
import numpy as np
import gymnasium as gym
import commaware

def threads():
    return len(os.listdir("/proc/self/task"))

def stepped_env(seed=0, steps=3):
    # One env stepped in this process, both planner kinds included: what used to start
    # rayon's global pool.
    env = gym.make("commaware/TargetTracking-v0")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(steps):
        env.step(env.action_space.sample())
    env.unwrapped.planner_action("chnl_optimal")
    env.unwrapped.planner_action("tgt")
    return env
"""


def run_script(tmp_path: Path, body: str) -> list[str]:
    """Runs PREAMBLE + body as a script in its own session; kills the whole group on timeout."""
    script = tmp_path / "scenario.py"
    script.write_text(PREAMBLE + "\nif __name__ == '__main__':\n" + textwrap.indent(textwrap.dedent(body), "    "))
    # The child imports the same commaware build as this process (and `tests` from the repo).
    path = [str(Path(commaware.__file__).resolve().parents[1]), str(ROOT), os.environ.get("PYTHONPATH", "")]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in path if p))
    proc = subprocess.Popen(
        [sys.executable, str(script)],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the script and every process it forked
        out, err = proc.communicate()
        pytest.fail(f"hung (killed after {TIMEOUT_S} s)\nstdout:\n{out}\nstderr:\n{err}")
    assert proc.returncode == 0, f"exit {proc.returncode}\nstdout:\n{out}\nstderr:\n{err}"
    return out.strip().splitlines()


def test_a_stepped_env_starts_no_threads_and_async_make_vec_forks(tmp_path):
    """The issue's repro: step an env (and both planners), then make_vec async (fork)."""
    lines = run_script(
        tmp_path,
        """
        import multiprocessing as mp
        assert mp.get_start_method() == "fork", mp.get_start_method()
        before = threads()
        env = stepped_env()
        print("new threads", threads() - before)
        venv = gym.make_vec("commaware/TargetTracking-v0", num_envs=2, vectorization_mode="async")
        obs, _ = venv.reset(seed=0)
        venv.action_space.seed(0)
        for _ in range(4):
            obs, rewards, *_ = venv.step(venv.action_space.sample())
        assert rewards.shape == (2,) and np.isfinite(rewards).all()
        venv.close()
        env.step(env.action_space.sample())  # the parent's env still works
        print("ok")
        """,
    )
    assert lines[-2:] == ["new threads 0", "ok"]


@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_sb3_subproc_vec_env_after_stepping_an_env(tmp_path, start_method):
    lines = run_script(
        tmp_path,
        f"""
        from stable_baselines3.common.vec_env import SubprocVecEnv
        env = stepped_env()
        fns = [lambda: gym.make("commaware/TargetTracking-v0") for _ in range(2)]
        venv = SubprocVecEnv(fns, start_method={start_method!r})
        venv.seed(0)
        obs = venv.reset()
        for _ in range(4):
            obs, rewards, dones, infos = venv.step(np.stack([venv.action_space.sample() for _ in range(2)]))
        assert rewards.shape == (2,) and np.isfinite(rewards).all()
        venv.close()
        print("ok")
        """,
    )
    assert lines[-1] == "ok"


def test_a_native_vector_env_from_the_parent_works_in_a_forked_child(tmp_path):
    """The batch's pool from the parent is never used in the child: the child starts its own,
    and its results equal a fresh vector env's with the same seed (and the parent's)."""
    lines = run_script(
        tmp_path,
        """
        import pickle
        ID, N, SEED = "commaware/TargetTracking-v0", 2, 7

        def make():
            return gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point", num_threads=2)

        space = make().action_space
        space.seed(1)
        actions = [space.sample() for _ in range(10)]

        def digest(out):
            obs, rewards, terminated, truncated, _ = out
            return pickle.dumps((sorted((k, v.tobytes()) for k, v in obs.items()), rewards.tobytes()))

        venv = make()
        venv.reset(seed=SEED)
        for a in actions[:5]:
            venv.step(a)  # the batch's pool runs in the parent
        pid = os.fork()
        if pid == 0:
            try:
                tail = [digest(venv.step(a)) for a in actions[5:]]
                venv.unwrapped._batch.planner_action(0, "chnl_optimal")
                fresh = make()
                fresh.reset(seed=SEED)
                ref = [digest(fresh.step(a)) for a in actions][5:]
                os._exit(0 if tail == ref else 3)
            except BaseException:
                import traceback
                traceback.print_exc()
                os._exit(4)
        _, status = os.waitpid(pid, 0)
        print("child exit", os.waitstatus_to_exitcode(status))
        parent = [digest(venv.step(a)) for a in actions[5:]]  # the parent's pool still works
        fresh = make()
        fresh.reset(seed=SEED)
        print("parent equal", parent == [digest(fresh.step(a)) for a in actions][5:])
        """,
    )
    assert lines[-2:] == ["child exit 0", "parent equal True"]
