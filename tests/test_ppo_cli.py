"""What tripped a new user of ``python -m train.ppo``: Ctrl-C (one line naming the checkpoint and the ``--resume``
command, exit 130), two runs in one ``--out`` (a lock naming the owner; a dead owner's lock taken over), and how to
shorten a run (in ``--help``)."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

from tests.test_train import ROOT, tiny_config, write
from train.ppo import LOCK_FILE, RunLocked, run_lock
from train.ppo import main as ppo_main

#: Restores Python's Ctrl-C handler in a subprocess: a parent that ignores SIGINT (a background job) hands that
#: on, and Python then never raises KeyboardInterrupt.
_SIGINT = "import signal; signal.signal(signal.SIGINT, signal.default_int_handler)\n"


def _spawn(code: str, *args: str) -> subprocess.Popen:
    """``python -c code args`` in the checkout, taking Ctrl-C (SIGINT) as from a terminal."""
    return subprocess.Popen(
        [sys.executable, "-c", _SIGINT + code, *args],
        cwd=ROOT,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(check, proc: subprocess.Popen, what: str, timeout: float = 300) -> None:
    deadline = time.monotonic() + timeout
    while not check():
        if proc.poll() is not None:
            raise AssertionError(f"the process ended before {what}: {proc.communicate()}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def test_help_says_how_to_shorten_a_run(capsys):
    with pytest.raises(SystemExit) as e:
        ppo_main(["--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "A shorter run: --total-timesteps N" in text and "instead of the config's n_timesteps" in text


@pytest.mark.slow
def test_a_second_run_in_the_folder_is_refused_and_ctrl_c_names_the_resume_command(tmp_path, capsys):
    cfg = write(tmp_path, tiny_config(checkpoint_freq=64, eval_freq=0))
    out = tmp_path / "run"
    progress = out / "checkpoint" / "progress.json"
    cmd = ["-m", "train.ppo", "--config", str(cfg), "--out", str(out), "--total-timesteps", "1000000"]
    proc = _spawn(
        "import runpy, sys; sys.argv[0] = 'train.ppo'; runpy.run_module('train.ppo', run_name='__main__')", *cmd[2:]
    )
    try:
        _wait_for(lambda: progress.is_file() and json.loads(progress.read_text())["num_timesteps"] >= 128, proc, "ckpt")
        # A second run into the same folder: refused, naming the first.
        assert ppo_main(["--config", str(cfg), "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"is in use by another training run (pid {proc.pid} on " in err
        assert "wait for it to end, stop it, or give another --out" in err
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    line = stderr.strip().splitlines()[-1]
    steps = json.loads(progress.read_text())["num_timesteps"]
    assert steps >= 128 and steps % 64 == 0  # whole rollouts, as every checkpoint
    resume = shlex.join(["python", *cmd, "--resume"])
    assert line == f"interrupted: the checkpoint {out / 'checkpoint'} holds {steps:,} steps; resume with: {resume}"
    assert (out / LOCK_FILE).read_text() == ""  # released
    # The checkpoint resumes (to a nearer total than the printed command's).
    assert ppo_main(["--config", str(cfg), "--out", str(out), "--resume", "--total-timesteps", str(steps + 64)]) == 0
    assert json.loads((out / "progress.json").read_text())["num_timesteps"] == steps + 64
    assert "took over" not in capsys.readouterr().out


def test_the_lock_of_a_dead_run_is_taken_over_with_a_note(tmp_path):
    out = tmp_path / "run"
    holder = "import sys, time; from pathlib import Path; from train.ppo import run_lock\n"
    holder += "with run_lock(Path(sys.argv[1])):\n    print('locked', flush=True)\n    time.sleep(300)\n"
    proc = _spawn(holder, str(out))
    try:
        assert proc.stdout is not None and proc.stdout.readline() == "locked\n"
        with pytest.raises(RunLocked, match=rf"pid {proc.pid} on "), run_lock(out):
            pass
        proc.send_signal(signal.SIGKILL)  # dies holding it: no clean-up
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.communicate()
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == proc.pid
    notes: list[str] = []
    with run_lock(out, log=notes.append):
        assert json.loads((out / LOCK_FILE).read_text())["pid"] == os.getpid()
    assert len(notes) == 1 and f"took over the stale lock {out / LOCK_FILE} of pid {proc.pid} on " in notes[0]
    assert "which is no longer running" in notes[0]
    with run_lock(out, log=notes.append):  # a lock released cleanly is taken without a note
        pass
    assert len(notes) == 1
    assert not Path(out / LOCK_FILE).read_text()
