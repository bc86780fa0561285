"""Callbacks and helpers of ``train.ppo``: timing, episode statistics, atomic checkpoints, paired validation,
progress bar.

Checkpoints and validations run at the start of a rollout (after the previous PPO update), so a checkpoint
holds a model trained on every step it counts, and ``num_timesteps`` is a whole number of rollouts: a
``--resume`` then ends at exactly the total of an uninterrupted run.
"""

from __future__ import annotations

import copy
import json
import pickle
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecNormalize

from baselines.residual import AGENT_FILE, Residual
from baselines.results import atomic_write, write_text

__all__ = [
    "CheckpointCallback",
    "EpisodeStatsCallback",
    "ProgressBarCallback",
    "TimedVecEnv",
    "TimingCallback",
    "ValidationCallback",
    "save_agent",
]


def save_agent(
    folder: Path,
    model: Any,
    vecnormalize: VecNormalize | None,
    residual: Residual | None,
    extra: dict[str, Any] | None = None,
) -> None:
    """``model.zip``, ``vecnormalize.pkl`` (if any), ``agent.json`` (residual spec, algorithm) and ``progress.json``
    (``num_timesteps`` and ``extra``), each atomically; ``progress.json`` last (it marks a complete save)."""
    atomic_write(folder / "model.zip", model.save)  # SB3 writes its zip to an open binary file as to a path
    if vecnormalize is not None:
        atomic_write(folder / "vecnormalize.pkl", lambda f: pickle.dump(vecnormalize, f))  # = VecNormalize.save
    agent = {"residual": None if residual is None else residual.to_dict(), "algo": type(model).__name__.lower()}
    write_text(folder / AGENT_FILE, json.dumps(agent))
    progress = {"num_timesteps": int(model.num_timesteps), **(extra or {})}
    write_text(folder / "progress.json", json.dumps(progress, indent=2))


class TimedVecEnv(VecEnvWrapper):
    """Accumulates the seconds spent in the wrapped env's ``reset``/``step_wait`` (the env's own time)."""

    def __init__(self, venv: VecEnv):
        super().__init__(venv)
        self.env_seconds = 0.0
        self.env_steps = 0

    def reset(self):
        t0 = time.perf_counter()
        obs = self.venv.reset()
        self.env_seconds += time.perf_counter() - t0
        return obs

    def step_wait(self):
        t0 = time.perf_counter()
        out = self.venv.step_wait()
        self.env_seconds += time.perf_counter() - t0
        self.env_steps += self.num_envs
        return out


class TimingCallback(BaseCallback):
    """Splits the wall time into rollout collection and PPO update; the env's and the planner's share of the
    collection come from :class:`TimedVecEnv` and the residual wrapper. ``phases`` holds other callbacks'
    seconds (checkpoints, validation) so they are not counted as update time."""

    def __init__(self, timed: TimedVecEnv, planner: Any = None):
        super().__init__()
        self.timed = timed
        self.planner = planner
        self.phases: dict[str, float] = {"checkpoint": 0.0, "validation": 0.0}
        self.rollout_seconds = 0.0
        self.steps = 0
        self._t_rollout = 0.0
        self._phases_at_start = 0.0
        self._t0 = time.perf_counter()

    def _on_training_start(self) -> None:
        self._t0 = time.perf_counter()
        self._steps0 = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        # Runs before the other callbacks' rollout start: their checkpoint/validation time is subtracted.
        self._t_rollout = time.perf_counter()
        self._phases_at_start = sum(self.phases.values())

    def _on_rollout_end(self) -> None:
        inside = sum(self.phases.values()) - self._phases_at_start
        self.rollout_seconds += time.perf_counter() - self._t_rollout - inside
        split = self.split()
        for key, value in split.items():
            self.logger.record(f"time/{key}", value)

    def _on_step(self) -> bool:
        return True

    def split(self) -> dict[str, float]:
        """Seconds and fractions of the wall time so far."""
        wall = time.perf_counter() - self._t0
        env = self.timed.env_seconds
        planner = getattr(self.planner, "planner_seconds", 0.0)
        planner += getattr(getattr(self.planner, "twin", None), "planner_seconds", 0.0)
        other = sum(self.phases.values())
        # The rollout time includes the env (timed inside it) and the planner (in the wrapper, outside it).
        inference = max(self.rollout_seconds - env - planner, 0.0)
        update = max(wall - self.rollout_seconds - other, 0.0)
        steps = self.model.num_timesteps - self._steps0 if self.model is not None else 0
        out = {
            "wall_s": wall,
            "steps": float(steps),
            "steps_per_s": steps / wall if wall > 0 else 0.0,
            "env_s": env,
            "planner_s": planner,
            "inference_s": inference,
            "update_s": update,
            "checkpoint_s": self.phases["checkpoint"],
            "validation_s": self.phases["validation"],
        }
        for key in ("env", "planner", "inference", "update", "checkpoint", "validation"):
            out[f"{key}_frac"] = out[f"{key}_s"] / wall if wall > 0 else 0.0
        return out


class EpisodeStatsCallback(BaseCallback):
    """Logs ``rollout/ep_mean_trace_p``: the time-averaged tr P of the episodes ended in the last rollout (the
    evaluation metric, from ``info["trace_p"]``), next to VecMonitor's ``ep_rew_mean``; with a planner twin also
    ``rollout/ep_diff_trace_p_vs_twin`` (paired, negative: better than the planner)."""

    def __init__(self) -> None:
        super().__init__()
        self._sums: np.ndarray | None = None
        self._counts: np.ndarray | None = None
        self._done: list[float] = []
        self._twin_sums: np.ndarray | None = None
        self._twin_done: list[float] = []

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        dones = self.locals["dones"]
        if self._sums is None:
            self._sums = np.zeros(len(infos))
            self._twin_sums = np.zeros(len(infos))
            self._counts = np.zeros(len(infos))
        assert self._counts is not None and self._twin_sums is not None
        for i, info in enumerate(infos):
            if "trace_p" in info:
                self._sums[i] += float(info["trace_p"])
                self._twin_sums[i] += float(info.get("twin_trace_p", np.nan))
                self._counts[i] += 1
            if dones[i] and self._counts[i] > 0:
                self._done.append(self._sums[i] / self._counts[i])
                self._twin_done.append(self._twin_sums[i] / self._counts[i])
                self._sums[i] = 0.0
                self._twin_sums[i] = 0.0
                self._counts[i] = 0
        return True

    def _on_rollout_end(self) -> None:
        if self._done:
            self.logger.record("rollout/ep_mean_trace_p", float(np.mean(self._done)))
            if np.all(np.isfinite(self._twin_done)):
                # Paired with the planner twin (train.planner_twin): agent minus twin, negative is better.
                self.logger.record(
                    "rollout/ep_diff_trace_p_vs_twin", float(np.mean(self._done) - np.mean(self._twin_done))
                )
            self._done = []
            self._twin_done = []


class CheckpointCallback(BaseCallback):
    """Saves ``out/checkpoint/`` (see :func:`save_agent`) every ``freq`` steps, at a rollout start; then calls
    ``on_save(folder, progress)`` if given (``train.sweep`` reports the checkpoint to Tune there).

    :meth:`save_interrupted` (after Ctrl-C) saves the state at the start of the interrupted rollout: the policy
    does not change while a rollout is collected, so that is a checkpoint like the others (whole rollouts, the
    VecNormalize statistics of that moment)."""

    def __init__(
        self,
        folder: Path,
        freq: int,
        vecnormalize: VecNormalize | None,
        residual: Residual | None,
        timing: TimingCallback | None = None,
        extra: Callable[[], dict[str, Any]] | None = None,
        on_save: Callable[[Path, dict[str, Any]], None] | None = None,
    ):
        super().__init__()
        self.folder = folder
        self.freq = int(freq)
        self.vecnormalize = vecnormalize
        self.residual = residual
        self.timing = timing
        self.extra = extra
        self.on_save = on_save
        self._last = 0
        self._rollout_start: int | None = None  # steps at the start of the rollout being collected, None in an update
        self._stats: Any = None

    def _on_training_start(self) -> None:
        self._last = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        self._rollout_start = int(self.model.num_timesteps)
        if self.vecnormalize is not None:
            stats = vars(self.vecnormalize)  # obs_rms only with norm_obs
            self._stats = {k: copy.deepcopy(stats[k]) for k in ("obs_rms", "ret_rms") if k in stats}
        if self.freq > 0 and self.model.num_timesteps - self._last >= self.freq:
            self.save()

    def _on_rollout_end(self) -> None:
        self._rollout_start = None  # the PPO update follows: the policy changes

    def save(self, report: bool = True) -> None:
        t0 = time.perf_counter()
        extra = self.extra() if self.extra else None
        save_agent(self.folder, self.model, self.vecnormalize, self.residual, extra)
        self._last = self.model.num_timesteps
        if report and self.on_save is not None:
            self.on_save(self.folder, {"num_timesteps": int(self.model.num_timesteps), **(extra or {})})
        if self.timing is not None:
            self.timing.phases["checkpoint"] += time.perf_counter() - t0

    def save_interrupted(self) -> bool:
        """Saves the state at the start of the interrupted rollout if it is newer than the last checkpoint;
        False (nothing saved) when the interruption came during a PPO update or before the first rollout."""
        if self.model is None or self._rollout_start is None or self._rollout_start <= self._last:
            return False
        self.model.num_timesteps = self._rollout_start
        if self.vecnormalize is not None and self._stats is not None:
            vars(self.vecnormalize).update(self._stats)
        self.save(report=False)
        return True

    def _on_step(self) -> bool:
        return True


#: Validation metrics (``EpisodeRecord`` scalars) -> +1 if lower is better, -1 if higher is better.
METRIC_SENSE = {"mean_trace_p": 1, "final_anmse": 1, "episode_return": -1}


class ValidationCallback(BaseCallback):
    """Paired validation against the baselines every ``freq`` steps (and at the start), at a rollout start.

    The current model acts deterministically through the episode runner of ``baselines`` (one env, the same
    seeds as the baselines, which are run once), and ``eval/<metric>``, ``eval/<baseline>_<metric>`` and
    ``eval/diff_vs_best`` (paired mean difference to the best baseline, signed so that negative means the agent
    is better) go to the log. ``metric`` is an :class:`~baselines.runner.EpisodeRecord` scalar (see
    :data:`METRIC_SENSE`): ``mean_trace_p`` (tracking ids), ``final_anmse`` (ChannelLearning) or
    ``episode_return``. The best model so far is saved to ``out/best/``.
    """

    def __init__(
        self,
        env_id: str,
        scenario: str | None,
        overrides: dict[str, Any],
        seeds: Sequence[int],
        baselines: Sequence[str],
        freq: int,
        out: Path,
        vecnormalize: VecNormalize | None,
        residual: Residual | None,
        timing: TimingCallback | None = None,
        log: Callable[[str], None] = print,
        metric: str = "mean_trace_p",
    ):
        super().__init__()
        if metric not in METRIC_SENSE:
            raise ValueError(f"invalid metric {metric!r}; valid: {', '.join(METRIC_SENSE)}")
        self.metric = metric
        self.sense = METRIC_SENSE[metric]
        self.env_id = env_id
        self.scenario = scenario
        self.overrides = overrides
        self.seeds = list(seeds)
        self.baselines = list(baselines)
        self.freq = int(freq)
        self.out = out
        self.vecnormalize = vecnormalize
        self.residual = residual
        self.timing = timing
        self.log = log
        self.reference: dict[str, np.ndarray] = {}
        self.history: list[dict[str, float]] = []
        self.best = float("inf")
        self._last = -(10**18)

    def _on_training_start(self) -> None:
        from baselines.runner import Chunk, run_chunk

        t0 = time.perf_counter()
        cache = self.out / "validation_baselines.json"
        key = {
            "env_id": self.env_id,
            "scenario": self.scenario,
            "overrides": repr(sorted(self.overrides.items())),
            "metric": self.metric,
        }
        cached = json.loads(cache.read_text()) if cache.is_file() else {}
        if cached.get("key") == key and cached.get("seeds") == self.seeds:
            self.reference = {k: np.asarray(v) for k, v in cached["values"].items()}
        for spec in self.baselines:
            if spec not in self.reference:
                chunk = Chunk(self.env_id, spec, tuple(self.seeds), self.scenario, self.overrides)
                self.reference[spec] = np.array([getattr(r, self.metric) for r in run_chunk(chunk)])
        write_text(
            cache,
            json.dumps({"key": key, "seeds": self.seeds, "values": {k: v.tolist() for k, v in self.reference.items()}}),
        )
        best = self.out / "best" / "progress.json"
        self.best = float(json.loads(best.read_text()).get(self.metric, np.inf)) if best.is_file() else float("inf")
        # A resumed run (num_timesteps > 0: the checkpoint's) keeps the validations up to its checkpoint; those of
        # the interrupted run after it are done again.
        history = self.out / "validation.json"
        if self.model.num_timesteps > 0 and history.is_file():
            done = self.model.num_timesteps
            self.history = [row for row in json.loads(history.read_text()) if row["num_timesteps"] <= done]
            if self.history:
                self._last = int(self.history[-1]["num_timesteps"])
        if self.timing is not None:
            self.timing.phases["validation"] += time.perf_counter() - t0

    def _on_rollout_start(self) -> None:
        if self.freq > 0 and self.model.num_timesteps - self._last >= self.freq:
            self.validate()

    def evaluate(self) -> np.ndarray:
        """The metric of the current model on each validation seed."""
        from baselines.policies import SB3Policy
        from baselines.runner import make_env, run_episode

        env = make_env(self.env_id, self.scenario, self.overrides)
        try:
            policy = SB3Policy(model=self.model, vecnormalize=self.vecnormalize, residual=self.residual, env=env)
            return np.array([getattr(run_episode(env, policy, s), self.metric) for s in self.seeds])
        finally:
            env.close()

    def validate(self) -> dict[str, float]:
        t0 = time.perf_counter()
        self._last = self.model.num_timesteps
        agent = self.evaluate()
        row: dict[str, float] = {"num_timesteps": float(self.model.num_timesteps), self.metric: float(agent.mean())}
        best_name = min(self.reference, key=lambda k: self.sense * self.reference[k].mean()) if self.reference else None
        for name, values in self.reference.items():
            row[f"{name}_{self.metric}"] = float(values.mean())
        if best_name is not None:
            row["diff_vs_best"] = float(self.sense * (agent - self.reference[best_name]).mean())
        for key, value in row.items():
            if key != "num_timesteps":
                self.logger.record(f"eval/{key}", value)
        self.history.append(row)
        text = " ".join(f"{k}={v:.4g}" for k, v in row.items())
        self.log(f"[validation] {text} (best baseline: {best_name}, {len(self.seeds)} seeds)")
        if self.sense * row[self.metric] < self.sense * self.best or not np.isfinite(self.best):
            self.best = row[self.metric]
            save_agent(self.out / "best", self.model, self.vecnormalize, self.residual, {self.metric: self.best})
        write_text(self.out / "validation.json", json.dumps(self.history, indent=1))
        if self.timing is not None:
            self.timing.phases["validation"] += time.perf_counter() - t0
        return row

    def _on_step(self) -> bool:
        return True


class ProgressBarCallback(BaseCallback):
    """A tqdm bar over the total steps (``initial`` = the steps of a resumed checkpoint)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = int(total)
        self.bar: Any = None

    def _on_training_start(self) -> None:
        import sys

        from tqdm import tqdm

        tty = sys.stderr.isatty()
        self.bar = tqdm(
            total=self.total,
            initial=self.model.num_timesteps,
            unit="step",
            dynamic_ncols=tty,
            mininterval=0.5 if tty else 30.0,
        )

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.close()

    def close(self) -> None:
        """Closes the bar (the end of training, or Ctrl-C: the next line starts on a new line)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
