"""The native batched environment: ``gymnasium.make_vec(id, n, vectorization_mode="vector_entry_point")``.

All sub-environments step in Rust (``commaware._core.BatchSim``) in parallel, on the calling
thread and a rayon pool owned by the batch (started in each process on first use, so a batch
also works in a forked child), with the GIL released. Each sub-environment has its own random
streams, so results are bit-identical for any ``num_threads``.

- **Autoreset**: ``AutoresetMode.SAME_STEP``. When a sub-env ends (truncation at
  ``max_episode_steps``; the envs never terminate), the same ``step`` call resets it and
  returns the first observation of the new episode; the last observation and info of the old
  one are in ``infos["final_obs"]`` (an object array, ``None`` where not ended) and
  ``infos["final_info"]``, masked by ``infos["_final_obs"]`` / ``infos["_final_info"]``. This
  matches stable-baselines3's convention (``terminal_observation``) with no wasted step.
- **Seeding**: ``reset(seed=s)`` seeds sub-env i with ``s + i`` (a list seeds each), exactly as
  ``env.reset(seed=s + i)`` seeds a single env: a numpy generator from that seed gives the u64
  of each episode, the first at this reset and the next at each autoreset. So sub-env i equals
  the single env ``gymnasium.make(id)`` reset with ``seed + i`` and then reset without a seed
  after each episode, step for step.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from commaware import _core
from commaware.envs import RENDER_FPS, action_space, build_scenario, observation_space

__all__ = ["ChannelLearningVectorEnv", "CommAwareVectorEnv", "TargetTrackingVectorEnv"]

_SEED_HIGH = 2**63


def _rebuild(cls: type[_NativeVectorEnv], config: dict[str, Any]) -> _NativeVectorEnv:
    return cls(**config)


class _NativeVectorEnv(VectorEnv):
    """A batch of ``num_envs`` environments of one task stepped in Rust."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": RENDER_FPS,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }
    _task: ClassVar[str]

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        scenario: str | _core.Scenario | None = None,
        num_threads: int | None = None,
        **overrides: Any,
    ):
        """Args:
        num_envs: number of sub-environments.
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns one frame per sub-env).
        scenario: a preset name or a ``commaware.Scenario``.
        num_threads: threads stepping the batch, the calling one included (``None``: one per core);
            results do not depend on it.
        **overrides: scenario keys, as for the single env (``max_episode_steps`` truncates here).
        """
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"invalid render_mode: {render_mode!r}, expected one of {self.metadata['render_modes']}")
        self._config: dict[str, Any] = {
            "num_envs": num_envs,
            "render_mode": render_mode,
            "scenario": scenario,
            "num_threads": num_threads,
            **overrides,
        }
        self.scenario = build_scenario(self._task, scenario, overrides)
        self._batch = _core.BatchSim(self.scenario, num_envs, num_threads)
        self.num_envs = num_envs
        self.render_mode = render_mode
        self.single_observation_space = observation_space(self._batch)
        self.single_action_space = action_space(self.scenario)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs: list[np.random.Generator] = []
        self._next_seeds = np.zeros(num_envs, dtype=np.uint64)
        self._renderers: list[Any] = []

    @property
    def num_threads(self) -> int:
        """Threads stepping the batch (the calling one included)."""
        return self._batch.num_threads

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Resets every sub-env; sub-env i is seeded ``seed + i`` (see the module docs)."""
        if options:
            raise ValueError(f"invalid options: this environment takes none, got {sorted(options)}")
        if seed is None and self._rngs:
            # Like env.reset() of a seeded single env: the next episode of each sub-env's sequence.
            first = self._next_seeds.copy()
        else:
            if seed is None or isinstance(seed, (int, np.integer)):
                seeds: list[int | None] = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
            else:
                seeds = list(seed)
                if len(seeds) != self.num_envs:
                    raise ValueError(f"invalid seed: a list of {self.num_envs} seeds is needed, got {len(seeds)}")
            super().reset(seed=seeds[0])
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
            first = np.array([rng.integers(0, _SEED_HIGH) for rng in self._rngs], dtype=np.uint64)
        self._next_seeds = np.array([rng.integers(0, _SEED_HIGH) for rng in self._rngs], dtype=np.uint64)
        obs, info = self._batch.reset(first)
        return obs, self._infos(info)

    def step(self, actions: Any) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Steps every sub-env (in parallel, GIL released); ended ones reset in the same call."""
        obs, rewards, terminated, truncated, info, finals = self._batch.step(actions, self._next_seeds)
        infos = self._infos(info)
        if finals:
            done = np.zeros(self.num_envs, dtype=bool)
            final_obs = np.full(self.num_envs, None, dtype=object)
            final_info: dict[str, Any] = {}
            for i, f_obs, f_info in finals:
                done[i] = True
                final_obs[i] = f_obs
                self._next_seeds[i] = self._rngs[i].integers(0, _SEED_HIGH)
                for key, value in f_info.items():
                    if key not in final_info:
                        final_info[key] = np.zeros(self.num_envs, dtype=np.asarray(value).dtype)
                    final_info[key][i] = value
            for key in list(final_info):
                final_info["_" + key] = done
            infos.update({"final_obs": final_obs, "_final_obs": done, "final_info": final_info, "_final_info": done})
        return obs, rewards, terminated, truncated, infos

    def _infos(self, info: dict[str, np.ndarray]) -> dict[str, Any]:
        mask = np.ones(self.num_envs, dtype=bool)
        out: dict[str, Any] = {}
        for key, value in info.items():
            out[key] = value
            out["_" + key] = mask
        return out

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One uint8 (H, W, 3) frame per sub-env (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        from commaware.render import Renderer

        if not self._renderers:
            self._renderers = [Renderer("rgb_array", RENDER_FPS) for _ in range(self.num_envs)]
        return tuple(r.draw(self._batch.render_state(i)) for i, r in enumerate(self._renderers))

    def planner_actions(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int = _core.GREEDY_HORIZON,
        beam_width: int = _core.NONMYOPIC_BEAM_WIDTH,
        value: _core.LeafValue | None = None,
    ) -> np.ndarray:
        """The planner's action of every sub-env (see ``planner_action`` of the single env): one Rust call on
        the batch's threads, float32 (num_envs, 2) or int64 (num_envs,) for a discrete action space."""
        return self._batch.planner_actions(objective, gamma, horizon, beam_width, None, value)

    def planner_leaves(
        self,
        objective: str,
        gamma: float | None = None,
        horizon: int = _core.NONMYOPIC_HORIZON,
        beam_width: int = _core.NONMYOPIC_BEAM_WIDTH,
        value: _core.LeafValue | None = None,
    ) -> dict[str, np.ndarray]:
        """Every sub-env's planner action and its chosen final path's leaf features (``BatchSim.planner_leaves``):
        ``actions``, ``features`` (num_envs, len(LEAF_FEATURES))."""
        return self._batch.planner_leaves(objective, gamma, horizon, beam_width, None, value)

    def close_extras(self, **kwargs: Any) -> None:
        for r in self._renderers:
            r.close()
        self._renderers = []

    def __reduce__(self) -> tuple[Any, ...]:
        return (_rebuild, (type(self), self._config))


class ChannelLearningVectorEnv(_NativeVectorEnv):
    """Native batch of :class:`commaware.envs.ChannelLearningEnv`."""

    _task = "channel_learning"


class TargetTrackingVectorEnv(_NativeVectorEnv):
    """Native batch of :class:`commaware.envs.TargetTrackingEnv`."""

    _task = "target_tracking"


class CommAwareVectorEnv(_NativeVectorEnv):
    """Native batch of :class:`commaware.envs.CommAwareEnv`."""

    _task = "comm_aware"
