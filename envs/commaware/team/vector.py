"""Many teams stepped in Rust: :class:`TeamVectorEnv`, a Gymnasium ``VectorEnv`` whose sub-environments are the
robots of ``num_teams`` teams (``commaware._core.BatchTeam``: every team in one call, in parallel on the calling
thread and a rayon pool owned by the batch, GIL released; bit-identical for any ``num_threads``).

It is the vector env that SuperSuit builds from the PettingZoo env, without the Python loop over teams and
robots: ``TeamVectorEnv(num_teams, **kwargs)`` gives, step for step, what
``supersuit.concat_vec_envs_v1(supersuit.pettingzoo_env_to_vec_env_v1(TeamEnv(**kwargs)), num_teams,
base_class="gymnasium")`` gives (a test), so shared-parameter training (:mod:`train.team`) swaps one for the other:

- **Layout**: ``num_envs = num_teams * N``; row ``k N + i`` is robot ``i`` of team ``k`` (observations, rewards,
  terminations, truncations, infos). Actions come in the same rows: float (M N, 2) or int (M N,).
  ``robot_index=True``: row k N + i's ``index`` is robot i's one-hot (N,), as ``TeamEnv(robot_index=True)``'s.
- **Rewards**: every robot of a team gets the team's shared reward (float32, as SuperSuit).
  ``infos[row]`` is :class:`commaware.team.TeamEnv`'s info of that robot (``term``, ``team``, the single-robot
  keys).
- **Autoreset**: same step. A team whose episode ends (truncation after ``max_cycles`` steps) is reset in the same
  call: its rows hold the new episode's first observation, ``infos[row]`` the new episode's reset info plus
  ``terminal_observation`` (the robot's last observation), as SuperSuit's ``MarkovVectorEnv`` does.
- **Seeding**: ``reset(seed=s)`` seeds team ``k`` with ``s + k``: a numpy generator from that seed gives the u64
  of each of its episodes (as ``TeamEnv.reset(seed=s + k)`` and then ``reset()`` after each episode).
  ``reset()`` without a seed starts every team's next episode.

Spaces follow Gymnasium: ``single_observation_space`` / ``single_action_space`` are one robot's,
``observation_space`` / ``action_space`` the batch's. Evaluation (:mod:`baselines.team`) runs one team per episode
with the Rust planners and needs no batch.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from commaware import _core
from commaware.envs import RENDER_FPS, action_space
from commaware.team import INDEX_KEY, check_robot_index, index_entries, observation_space, team_arguments

__all__ = ["TeamVectorEnv"]

_SEED_HIGH = 2**63


def _rebuild(config: dict[str, Any]) -> TeamVectorEnv:
    return TeamVectorEnv(**config)


class TeamVectorEnv(VectorEnv):
    """``num_teams`` teams as one vector env of their robots (module docs)."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": [],
        "render_fps": RENDER_FPS,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }

    def __init__(
        self,
        num_teams: int = 1,
        task: str = "target_tracking",
        scenario: str | None = None,
        max_cycles: int | None = None,
        num_threads: int | None = None,
        robot_index: bool = False,
        **overrides: Any,
    ):
        """Args:
        num_teams: number of teams M.
        task, scenario, max_cycles, robot_index, **overrides: as :class:`commaware.team.TeamEnv`'s
            (``robot_index=True``: row k N + i's ``index`` is robot i's one-hot (N,)).
        num_threads: threads stepping the batch, the calling one included (``None``: one per core, or
            ``RAYON_NUM_THREADS``); results do not depend on it.
        """
        if isinstance(num_teams, bool) or not isinstance(num_teams, (int, np.integer)) or num_teams < 1:
            raise ValueError(f"invalid num_teams: a positive integer, got {num_teams!r}")
        self._config: dict[str, Any] = {
            "num_teams": num_teams,
            "task": task,
            "scenario": scenario,
            "max_cycles": max_cycles,
            "num_threads": num_threads,
            "robot_index": robot_index,
            **overrides,
        }
        preset = team_arguments(task, scenario, max_cycles, overrides)
        self.robot_index = check_robot_index(robot_index)
        self._batch = _core.BatchTeam(int(num_teams), preset, num_threads, task=task, **overrides)
        self.num_teams = int(num_teams)
        self.n_robots = self._batch.n_robots
        self.num_envs = self.num_teams * self.n_robots
        self.render_mode = None
        self.single_observation_space = observation_space(
            self._batch.observation_bounds(), self.n_robots, self.robot_index
        )
        self._index = np.tile(index_entries(self.n_robots), (self.num_teams, 1))  # row k N + i: robot i's one-hot
        self.single_action_space = action_space(self._batch.scenario)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] = []
        self._next_seeds = np.zeros(self.num_teams, dtype=np.uint64)
        self._saved_actions: Any = None

    @property
    def num_threads(self) -> int:
        """Threads stepping the batch (the calling one included)."""
        return self._batch.num_threads

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], list[dict[str, Any]]]:
        """Resets every team; team k is seeded ``seed + k`` (module docs). Returns the observations and one info
        dict per robot."""
        del options  # none are defined (as TeamEnv)
        if seed is None and self._rngs:
            first = self._next_seeds.copy()
        else:
            seeds = [None if seed is None else int(seed) + k for k in range(self.num_teams)]
            super().reset(seed=seeds[0])
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            first = np.array([rng.integers(0, _SEED_HIGH) for rng in self._rngs], dtype=np.uint64)
        self._next_seeds = np.array([rng.integers(0, _SEED_HIGH) for rng in self._rngs], dtype=np.uint64)
        obs, infos, teams = self._batch.reset(first)
        return self._with_index(obs), self._infos(infos, teams, np.zeros(self.num_envs))

    def step(
        self, actions: Any
    ) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Steps every team (in parallel, GIL released); ended teams reset in the same call (module docs)."""
        obs, rewards, terms, truncated, infos, teams, finals = self._batch.step(actions, self._next_seeds)
        n = self.n_robots
        out_infos = self._infos(infos, teams, terms)
        obs = self._with_index(obs)
        for k, last_obs, _last_infos, _last_team in finals:
            last_obs = self._with_index(last_obs, self._index[: self.n_robots])
            # SuperSuit's MarkovVectorEnv: the ended step's info, updated with the reset's, plus the last obs.
            for i in range(n):
                out_infos[k * n + i] = {
                    **out_infos[k * n + i],
                    "term": 0.0,
                    "terminal_observation": {key: v[i] for key, v in last_obs.items()},
                }
            self._next_seeds[k] = self._rngs[k].integers(0, _SEED_HIGH)
        truncs = np.repeat(truncated, n).astype(np.uint8)
        return (
            obs,
            np.repeat(rewards, n).astype(np.float32),
            np.zeros(self.num_envs, dtype=np.uint8),
            truncs,
            out_infos,
        )

    def _with_index(self, obs: dict[str, np.ndarray], index: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """``obs`` with the ``index`` entry (``robot_index=True``; ``index`` the rows' one-hots, default all rows)."""
        if self.robot_index:
            obs[INDEX_KEY] = (self._index if index is None else index).copy()
        return obs

    def _infos(self, infos: dict[str, np.ndarray], teams: dict[str, np.ndarray], terms: np.ndarray) -> list[dict]:
        """One info dict per robot, as ``TeamEnv``'s: the single-robot keys, ``term`` and ``team`` (Python
        scalars)."""
        keys = list(infos)
        cols = [infos[key].tolist() for key in keys]
        team_keys = list(teams)
        team_cols = [teams[key].tolist() for key in team_keys]
        per_team = [dict(zip(team_keys, row, strict=True)) for row in zip(*team_cols, strict=True)]
        terms_list = terms.tolist()
        n = self.n_robots
        return [
            {**dict(zip(keys, row, strict=True)), "term": terms_list[r], "team": dict(per_team[r // n])}
            for r, row in enumerate(zip(*cols, strict=True))
        ]

    def step_async(self, actions: Any) -> None:
        """SB3's two-part step (as SuperSuit's vector envs)."""
        self._saved_actions = actions

    def step_wait(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        return self.step(self._saved_actions)

    def env_is_wrapped(self, wrapper_class: Any) -> list[bool]:
        del wrapper_class
        return [False] * self.num_envs

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (self._config,))
