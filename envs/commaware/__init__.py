"""commaware: channel learning and communication-aware motion planning.

The numerics live in the Rust extension ``commaware._core``; this package re-exports its
public API and adds the Gymnasium environments. Equation numbers (Eq. 1-21) refer to the
paper "Channel Learning and Communication-Aware Motion Planning in Mobile Networks".

Importing the package registers the environments (Gymnasium 1.x has no plugin entry point):

| id | class | default scenario |
|---|---|---|
| ``commaware/ChannelLearning-v0`` | :class:`commaware.envs.ChannelLearningEnv` | ``paper_learning`` |
| ``commaware/TargetTracking-v0`` | :class:`commaware.envs.TargetTrackingEnv` | ``paper_tracking`` |
| ``commaware/CommAware-v0`` | :class:`commaware.envs.CommAwareEnv` | ``paper_tracking`` |

each with a ``vector_entry_point`` (the native batched env of :mod:`commaware.vector`) and the
preset's ``max_episode_steps``.
"""

import gymnasium as _gym

from commaware import _core
from commaware._core import *  # noqa: F403  (the extension's __all__ is the public API)

__version__ = _core.__version__
__all__ = list(_core.__all__)

#: id -> (class name in commaware.envs and commaware.vector, default preset: the Rust core's of the task).
ENV_IDS = {
    env_id: (name, _core.Scenario.default_preset(task))
    for env_id, name, task in (
        ("commaware/ChannelLearning-v0", "ChannelLearning", "channel_learning"),
        ("commaware/TargetTracking-v0", "TargetTracking", "target_tracking"),
        ("commaware/CommAware-v0", "CommAware", "comm_aware"),
    )
}


def _register() -> None:
    for env_id, (name, preset) in ENV_IDS.items():
        if env_id in _gym.registry:
            continue
        _gym.register(
            id=env_id,
            entry_point=f"commaware.envs:{name}Env",
            vector_entry_point=f"commaware.vector:{name}VectorEnv",
            max_episode_steps=_core.Scenario(preset).to_dict()["max_episode_steps"],
        )


_register()
