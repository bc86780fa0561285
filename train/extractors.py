"""A features extractor for the small channel-first belief maps, with the vector entries joined after it.

SB3's NatureCNN needs images of at least 36 x 36 (its 8x8/4 first layer); the maps are (5, 32, 32) float32
(already scaled by the env). ``MapCNN``: ``len(channels)`` 3x3 convolutions of stride 2 (32 -> 16 -> 8 -> 4),
one linear layer to ``features_dim``, then every other (vector) entry of the Dict observation, flattened and
concatenated. Kept small on purpose: the learner dominates the wall time on 2 cores (docs/performance.md).

``egocentric=S`` (issue 19) first crops the maps to S x S cells centred on the robot's cell (read from the
``robot`` entry, normalised to [-1, 1]; cells outside the map are 0 in every channel, so "free space" = 0 marks
them as not free): the CNN then sees the belief around the robot at fixed pixels, instead of having to find the
robot's cell from a vector joined after it. With S = 2 max(H, W) - 1 nothing is cut off wherever the robot is.
``target_channel=True`` adds one map channel (before the crop): 1 at the cell of the predicted target
x^(t+1|t) (``target[0:2]``, clipped to the map), 0 elsewhere, so the CNN sees where the target will be on the maps.
``pool=k`` (after the crop) averages each k x k block of cells into one pixel before the convolutions (the last
partial block averages the cells it has), so every cell still counts and the whole crop stays visible at 1/k the
resolution, for about 1/k^2 of the convolutions' cost (a 63 x 63 crop with k = 2: 32 x 32 pixels, the cost of the
un-cropped maps; ``channel_ppo.yaml``).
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
        egocentric: 0 (the maps as they are) or the odd side S of the crop centred on the robot's cell.
        robot_key: the entry with the robot's normalised position (x, y) in [-1, 1] (``egocentric`` only).
        target_channel: add the predicted target's cell as a map channel (``target`` entry, its first two values).
        pool: side k of the average pooling of the (cropped) maps before the convolutions (1: none).
    """

    def __init__(
        self,
        observation_space: gym.spaces.Dict,
        channels: Sequence[int] = (16, 32, 32),
        features_dim: int = 128,
        map_key: str = "maps",
        egocentric: int = 0,
        robot_key: str = "robot",
        target_channel: bool = False,
        pool: int = 1,
    ):
        if not isinstance(observation_space, gym.spaces.Dict) or map_key not in observation_space.spaces:
            raise ValueError(f"MapCNN needs a Dict observation space with {map_key!r}")
        maps = observation_space[map_key]
        if len(maps.shape) != 3:
            raise ValueError(f"MapCNN: {map_key!r} must be (C, H, W), got {maps.shape}")
        vector_keys = sorted(k for k in observation_space.spaces if k != map_key)
        vector_dim = sum(int(torch.tensor(observation_space[k].shape).prod()) for k in vector_keys)
        if isinstance(egocentric, bool) or not isinstance(egocentric, int) or egocentric < 0:
            raise ValueError(f"invalid egocentric: 0 or an odd crop size, got {egocentric!r}")
        if egocentric and (egocentric % 2 == 0 or robot_key not in observation_space.spaces):
            raise ValueError(f"invalid egocentric: an odd crop size and a {robot_key!r} entry, got {egocentric!r}")
        if isinstance(pool, bool) or not isinstance(pool, int) or pool < 1:
            raise ValueError(f"invalid pool: a positive int, got {pool!r}")
        super().__init__(observation_space, features_dim + vector_dim)
        if target_channel and "target" not in observation_space.spaces:
            raise ValueError("invalid target_channel: the observation has no 'target' entry")
        c, h, w = maps.shape
        c += int(bool(target_channel))
        self.target_channel = bool(target_channel)
        self.egocentric = int(egocentric)
        self.robot_key = robot_key
        if egocentric:
            h = w = egocentric
        self.pool = int(pool)
        h, w = -(-h // pool), -(-w // pool)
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

    @staticmethod
    def cells(pos: torch.Tensor, h: int, w: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(row, col) of the map cells of normalised positions ``pos`` (N, 2) in [-1, 1], clipped to the map."""
        col = torch.clamp(torch.floor((pos[:, 0] + 1.0) / 2.0 * w).long(), 0, w - 1)
        row = torch.clamp(torch.floor((pos[:, 1] + 1.0) / 2.0 * h).long(), 0, h - 1)
        return row, col

    def crop(self, maps: torch.Tensor, robot: torch.Tensor) -> torch.Tensor:
        """The (N, C, S, S) crop of ``maps`` (N, C, H, W) centred on the cells of ``robot`` (N, 2), 0 outside.

        Each map's visible part is copied by slices into a zero (N, S, S, C) canvas (not a gather of the S x S
        windows of the padded maps: several times slower), returned as an (N, C, S, S) view: the convolutions get
        the memory layout, hence the rounding, of the committed agents' training."""
        n, c, h, w = maps.shape
        s = self.egocentric
        row, col = self.cells(robot, h, w)
        out = maps.new_zeros(n, s, s, c)
        for i, (r0, c0) in enumerate(zip((row - s // 2).tolist(), (col - s // 2).tolist(), strict=True)):
            a0, a1, b0, b1 = max(r0, 0), min(r0 + s, h), max(c0, 0), min(c0 + s, w)  # the map's rows and columns
            out[i, a0 - r0 : a1 - r0, b0 - c0 : b1 - c0] = maps[i, :, a0:a1, b0:b1].permute(1, 2, 0)  # (r, c) at r - r0
        return out.permute(0, 3, 1, 2)

    def pooled(self, maps: torch.Tensor) -> torch.Tensor:
        """The means of the ``pool`` x ``pool`` blocks of ``maps`` (N, C, H, W): (N, C, ceil(H/k), ceil(W/k))."""
        k = self.pool
        return nn.functional.avg_pool2d(maps, k, stride=k, ceil_mode=True, count_include_pad=False)

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        maps = observations[self.map_key]
        if self.target_channel:
            n, _, h, w = maps.shape
            row, col = self.cells(observations["target"][:, 0:2], h, w)
            marker = torch.zeros(n, 1, h, w, dtype=maps.dtype, device=maps.device)
            marker[torch.arange(n, device=maps.device), 0, row, col] = 1.0
            maps = torch.cat([maps, marker], dim=1)
        if self.egocentric:
            maps = self.crop(maps, observations[self.robot_key])
        if self.pool > 1:
            maps = self.pooled(maps)
        parts = [self.cnn(maps)]
        parts += [observations[k].flatten(1) for k in self.vector_keys]
        return torch.cat(parts, dim=1)
