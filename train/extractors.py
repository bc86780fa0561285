"""A features extractor for the small channel-first belief maps, with the vector entries joined after it.

SB3's NatureCNN needs images of at least 36 x 36 (its 8x8/4 first layer); the maps are (5, 32, 32) float32
(already scaled by the env). ``MapCNN``: ``len(channels)`` 3x3 convolutions of stride 2 (32 -> 16 -> 8 -> 4),
one linear layer to ``features_dim``, then every other (vector) entry of the Dict observation, flattened and
concatenated. Kept small on purpose: the learner dominates the wall time on 2 cores (docs/performance.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["MapCNN"]


class MapCNN(BaseFeaturesExtractor):
    """CNN over ``observation_space[map_key]`` (C, H, W), concatenated with the flattened vector entries.

    Args:
        observation_space: a ``Dict`` with a 3-D Box ``map_key`` and 1-D Boxes.
        channels: output channels of the stride-2 3x3 convolutions.
        features_dim: width of the linear layer after the convolutions.
        map_key: the maps' key.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Dict,
        channels: Sequence[int] = (16, 32, 32),
        features_dim: int = 128,
        map_key: str = "maps",
    ):
        if not isinstance(observation_space, gym.spaces.Dict) or map_key not in observation_space.spaces:
            raise ValueError(f"MapCNN needs a Dict observation space with {map_key!r}")
        maps = observation_space[map_key]
        if len(maps.shape) != 3:
            raise ValueError(f"MapCNN: {map_key!r} must be (C, H, W), got {maps.shape}")
        vector_keys = sorted(k for k in observation_space.spaces if k != map_key)
        vector_dim = sum(int(torch.tensor(observation_space[k].shape).prod()) for k in vector_keys)
        super().__init__(observation_space, features_dim + vector_dim)
        c, h, w = maps.shape
        layers: list[nn.Module] = []
        in_c = c
        for out_c in channels:
            layers += [nn.Conv2d(in_c, int(out_c), kernel_size=3, stride=2, padding=1), nn.ReLU()]
            in_c = int(out_c)
        layers.append(nn.Flatten())
        conv = nn.Sequential(*layers)
        with torch.no_grad():
            n_flat = conv(torch.zeros(1, c, h, w)).shape[1]
        self.cnn = nn.Sequential(conv, nn.Linear(n_flat, features_dim), nn.ReLU())
        self.map_key = map_key
        self.vector_keys = vector_keys

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        parts = [self.cnn(observations[self.map_key])]
        parts += [observations[k].flatten(1) for k in self.vector_keys]
        return torch.cat(parts, dim=1)
