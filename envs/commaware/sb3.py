"""stable-baselines3 adapter of the native vector env (``pip install commaware[train]``).

``make_sb3_vec_env(id, n_envs)`` (or ``SB3VecEnv(venv)``) exposes
:class:`commaware.vector` batches as an SB3 ``VecEnv``: every sub-env steps in Rust in one
call; when one ends (``AutoresetMode.SAME_STEP``) its info carries ``terminal_observation``
and ``TimeLimit.truncated`` (True when it was cut by the time limit, the only way these envs
end), and the returned observation is the first of its next episode, as SB3 expects.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn
except ImportError as e:  # pragma: no cover - depends on the install
    raise ImportError("commaware.sb3 needs stable-baselines3: pip install 'commaware[train]'") from e

from commaware.vector import _NativeVectorEnv

__all__ = ["SB3VecEnv", "make_sb3_vec_env"]


def make_sb3_vec_env(env_id: str, n_envs: int = 1, seed: int | None = None, **kwargs: Any) -> SB3VecEnv:
    """``gymnasium.make_vec(env_id, n_envs, vectorization_mode="vector_entry_point", **kwargs)`` as an SB3 VecEnv."""
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **kwargs)
    out = SB3VecEnv(venv)
    if seed is not None:
        out.seed(seed)
    return out


class SB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a native commaware vector env."""

    def __init__(self, venv: gym.vector.VectorEnv):
        native = venv.unwrapped
        if not isinstance(native, _NativeVectorEnv):
            raise ValueError(f"invalid venv: must be a native commaware vector env, got {type(native).__name__}")
        self.venv = native
        self._actions: np.ndarray | None = None
        super().__init__(native.num_envs, native.single_observation_space, native.single_action_space)

    def reset(self) -> VecEnvObs:
        seed = None if self._seeds[0] is None else list(self._seeds)
        obs, infos = self.venv.reset(seed=seed)
        self.reset_infos = self._split(infos)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        dones = terminated | truncated
        split = self._split(infos)
        for i in np.flatnonzero(dones):
            split[i]["terminal_observation"] = infos["final_obs"][i]
            split[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, split

    def _split(self, infos: dict[str, Any]) -> list[dict[str, Any]]:
        keys = [k for k in infos if not k.startswith("_") and k not in ("final_obs", "final_info")]
        return [{k: infos[k][i] for k in keys} for i in range(self.num_envs)]

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    def _indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        # Every sub-env shares the scenario and spaces of the batch.
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"cannot set {attr_name!r}: the sub-envs of a native batch share their attributes")

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any):
        if method_name != "planner_action":
            raise AttributeError(f"env_method supports only 'planner_action', got {method_name!r}")
        return [self.venv._batch.planner_action(i, *method_args, **method_kwargs) for i in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
