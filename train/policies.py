"""``MapPolicy``: SB3's multi-input actor-critic with :class:`train.extractors.MapCNN` by default.

``zero_init_action=True`` zeroes the action head (weights and bias) after SB3's orthogonal init, so the
deterministic action is exactly 0 at the start: a residual agent (:mod:`train.wrappers`) starts as its planner.
RL Zoo names it ``policy: train.policies.MapPolicy``.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from torch import nn

from train.extractors import MapCNN

__all__ = ["MapPolicy"]


class MapPolicy(MultiInputActorCriticPolicy):
    """``MultiInputActorCriticPolicy`` with ``features_extractor_class=MapCNN`` and an optional zero action head."""

    def __init__(self, *args: Any, zero_init_action: bool = False, **kwargs: Any):
        kwargs.setdefault("features_extractor_class", MapCNN)
        self.zero_init_action = zero_init_action
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        if self.zero_init_action:
            nn.init.zeros_(self.action_net.weight)
            nn.init.zeros_(self.action_net.bias)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["zero_init_action"] = self.zero_init_action
        return data
