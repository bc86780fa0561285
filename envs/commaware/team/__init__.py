"""PettingZoo environments of a team: N robots over one base station's belief (``commaware._core.Team``).

The convention of PettingZoo's own modules: ``parallel_env(**kwargs)`` builds the
:class:`pettingzoo.ParallelEnv`, ``env(**kwargs)`` the AEC env through PettingZoo's
``parallel_to_aec``. Two environments:

| module | task | default preset |
|---|---|---|
| :mod:`commaware.team.tracking` | team target tracking | ``team_tracking`` |
| :mod:`commaware.team.learning` | team channel learning | ``team_learning`` |

(``commaware.team.parallel_env(task=...)`` builds either.) Every number is computed in Rust
(``commaware_core::team``; its module docs state the information model: only received packets
reach the station, a robot plans on the station's belief plus its own undelivered measurements).

- **Agents**: ``robot_0`` ... ``robot_{N-1}``; every step all act at once; no agent leaves before the
  episode ends (truncation after ``max_cycles`` steps, default the scenario's ``max_episode_steps``).
- **Observation** of each robot: the single-robot ``Dict`` of :mod:`commaware.envs` from its own belief
  (``maps``, ``robot``, ``target`` relative to it, ``time``, ``gamma``) plus ``others``: the other robots'
  positions, (N - 1, 2), normalised to [-1, 1] as ``robot``. With ``robot_index=True`` also ``index``: the
  one-hot (N,) of the robot's index (robot i: 1 at entry i), so that one shared policy can tell the robots apart
  on nearly identical observations (the default, ``False``, leaves the observation as it is; SuperSuit's
  ``agent_indicator_v0`` only takes Box and Discrete observations, not this ``Dict``).
- **Action**: the single-robot action space (``Box(-1, 1, (2,))`` or ``Discrete``).
- **Reward**: shared, the team's objective (tracking: the sum of the robots' information terms, or minus
  the station's tr P; channel learning: the decrease of the station's averaged variance over alpha);
  ``infos[agent]["term"]`` is the robot's own term, ``infos[agent]["team"]`` the station's diagnostics
  (``trace_p``, ``anmse``, ``n_measurements``, ``n_received``); the rest of ``infos[agent]`` is the
  single-robot info of that robot.
- **Rendering**: ``render_mode="rgb_array"`` (a uint8 (H, W, 3) frame of constant size per ``render()``, for
  video recorders) or ``"human"``: the single-robot panels (:mod:`commaware.render`) of the station's belief, with
  every robot's path.
- **Seeding**: ``reset(seed=s)`` seeds a numpy generator that gives the u64 of each episode (as the
  Gymnasium envs).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle, seeding
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from commaware import _core
from commaware.envs import RENDER_FPS, action_space

__all__ = [
    "INDEX_KEY",
    "TASKS",
    "TeamEnv",
    "check_robot_index",
    "env",
    "index_entries",
    "index_space",
    "observation_space",
    "parallel_env",
    "team_arguments",
]

#: task -> default preset.
TASKS = {"target_tracking": "team_tracking", "channel_learning": "team_learning", "comm_aware": "team_tracking"}

#: The observation entry of ``robot_index=True``.
INDEX_KEY = "index"


def index_entries(n_robots: int) -> np.ndarray:
    """The ``index`` entries of a team's N robots: row i is robot i's one-hot (N,), float32."""
    return np.eye(n_robots, dtype=np.float32)


def index_space(n_robots: int) -> spaces.Box:
    """The space of one robot's ``index`` entry: ``Box(0, 1, (N,))``."""
    return spaces.Box(low=0.0, high=1.0, shape=(n_robots,), dtype=np.float32)


def check_robot_index(robot_index: Any) -> bool:
    """``robot_index`` as a bool; ``TypeError`` naming it otherwise."""
    if not isinstance(robot_index, (bool, np.bool_)):
        raise TypeError(f"invalid robot_index: a bool, got {robot_index!r}")
    return bool(robot_index)


def team_arguments(task: str, scenario: str | None, max_cycles: int | None, overrides: dict[str, Any]) -> str:
    """Checks the keywords shared by :class:`TeamEnv` and :class:`commaware.team.vector.TeamVectorEnv` and returns
    the preset to build (``scenario``, else the task's default); ``max_cycles`` goes into ``overrides`` as
    ``max_episode_steps``. ``ValueError`` naming the keyword."""
    if task not in TASKS:
        raise ValueError(f"invalid task: {task!r}, expected one of {sorted(TASKS)}")
    if "task" in overrides:
        raise ValueError("invalid task: a keyword of the environment, not an override")
    if max_cycles is not None:
        if "max_episode_steps" in overrides:
            raise ValueError("invalid max_cycles: give max_cycles or max_episode_steps, not both")
        overrides["max_episode_steps"] = max_cycles
    return TASKS[task] if scenario is None else scenario


def observation_space(bounds: dict[str, Any], n_robots: int, robot_index: bool) -> spaces.Dict:
    """One robot's observation space from the team's ``observation_bounds()``, with ``index`` (``robot_index``)."""
    boxes: dict[str, spaces.Space[Any]] = {
        k: spaces.Box(low=lo, high=hi, dtype=np.float32) for k, (lo, hi) in bounds.items()
    }
    if robot_index:
        boxes[INDEX_KEY] = index_space(n_robots)
    return spaces.Dict(boxes)


class TeamEnv(ParallelEnv[str, dict[str, np.ndarray], Any], EzPickle):
    """A team of robots (module docs); ``TeamEnv(task, preset, max_cycles, render_mode, robot_index, **overrides)``,
    the overrides the keys of ``Scenario`` plus ``n_robots`` and ``robot_starts``; ``robot_index=True`` adds the
    robot's one-hot ``index`` to its observation."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "commaware_team_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        task: str = "target_tracking",
        scenario: str | None = None,
        max_cycles: int | None = None,
        render_mode: str | None = None,
        robot_index: bool = False,
        **overrides: Any,
    ):
        EzPickle.__init__(self, task, scenario, max_cycles, render_mode, robot_index, **overrides)  # by its arguments
        self.robot_index = check_robot_index(robot_index)
        preset = team_arguments(task, scenario, max_cycles, overrides)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"invalid render_mode: {render_mode!r}, expected one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._renderer: Any = None
        self._team = _core.Team(preset, task=task, **overrides)
        self.task = task
        self.max_cycles = int(self._team.to_dict()["max_episode_steps"])
        self.possible_agents = [f"robot_{i}" for i in range(self._team.n_robots)]
        self.agents: list[str] = []
        bounds = self._team.observation_bounds()
        single = action_space(self._team.scenario)
        self._obs_spaces = {
            a: observation_space(bounds, self._team.n_robots, self.robot_index) for a in self.possible_agents
        }
        self._index = index_entries(self._team.n_robots)
        self._act_spaces = {a: action_space(self._team.scenario) for a in self.possible_agents}
        self._discrete = isinstance(single, spaces.Discrete)
        self._np_random: np.random.Generator | None = None

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._act_spaces[agent]

    @property
    def team(self) -> _core.Team:
        """The Rust team (its planners: ``team.planner_actions``; the truth: ``team.target()``)."""
        return self._team

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, Any]]]:
        del options  # none are defined (PettingZoo's api_test passes some)
        if seed is not None or self._np_random is None:
            self._np_random, _ = seeding.np_random(seed)
        obs, infos, team = self._team.reset(int(self._np_random.integers(0, 2**63)))
        self.agents = list(self.possible_agents)
        infos_by_agent = {a: {**i, "term": 0.0, "team": team} for a, i in zip(self.agents, infos, strict=True)}
        if self.render_mode == "human":
            self.render()
        return self._per_agent(obs), infos_by_agent

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        if not self.agents:
            raise ValueError("invalid call: the episode has ended, call reset")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f"invalid actions: one per agent, missing {missing}")
        if self._discrete:
            a = np.asarray([int(actions[x]) for x in self.agents], dtype=np.int64)
        else:
            a = np.asarray([np.asarray(actions[x], dtype=np.float64).reshape(2) for x in self.agents])
        obs, reward, terms, infos, team = self._team.step(a)
        truncated = self._team.t >= self.max_cycles
        agents = self.agents
        out = (
            self._per_agent(obs),
            dict.fromkeys(agents, float(reward)),
            dict.fromkeys(agents, False),
            dict.fromkeys(agents, truncated),
            {x: {**i, "term": t, "team": team} for x, i, t in zip(agents, infos, terms, strict=True)},
        )
        if truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return out

    def _per_agent(self, obs: list[dict[str, np.ndarray]]) -> dict[str, dict[str, np.ndarray]]:
        if self.robot_index:
            for i, o in enumerate(obs):
                o[INDEX_KEY] = self._index[i].copy()
        return dict(zip(self.possible_agents, obs, strict=True))

    def planner_actions(self, team: str, objective: str, **kwargs: Any) -> dict[str, Any]:
        """The Rust team planner's actions by agent: ``team`` ``"independent"`` or ``"sequential"``, ``objective`` a
        ``planner_action`` objective or ``"trace_p"``; ``horizon``, ``beam_width``: the receding-horizon planners
        (``"trace_p"`` with ``horizon`` > 1: the receding-horizon team planner; ``commaware_core::team::planning``)."""
        a = self._team.planner_actions(team, objective, **kwargs)
        return {x: (int(a[i]) if self._discrete else a[i]) for i, x in enumerate(self.possible_agents)}

    def render(self) -> np.ndarray | None:
        """The frame of the station's belief with every robot's path (``commaware.render``: the single-robot
        panels; robot k > 0 in its own colour): uint8 (H, W, 3) for ``rgb_array`` (for a video recorder), ``None``
        (a window) for ``human``."""
        if self.render_mode is None:
            return None
        from commaware.render import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, self.metadata["render_fps"])
        return self._renderer.draw(self.render_state())

    def render_state(self) -> dict[str, Any]:
        """``Team.render_state()``: the truth, the station's belief and filter, ``trajectories`` (N, t + 1, 2) [m]."""
        return self._team.render_state()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def parallel_env(**kwargs: Any) -> TeamEnv:
    """The parallel env (``TeamEnv(**kwargs)``)."""
    return TeamEnv(**kwargs)


def env(**kwargs: Any):
    """The AEC env: PettingZoo's ``parallel_to_aec`` of :func:`parallel_env`."""
    return parallel_to_aec(parallel_env(**kwargs))
