"""The shared policy's features extractor: one linear layer with ReLU over the batch core's feature vector."""

from __future__ import annotations

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class EgocentricExtractor(BaseFeaturesExtractor):
    """SB3 features of the egocentric feature vector (:func:`warehouse_env.batch.features.features`).

    The vector is computed on the env side (the window around the robot, the
    offset to its delivery point, and the distance plane and flags); nothing
    in it depends on the robot's identity or absolute position, so what is
    learnt on one map carries over to others. This layer is ``Linear`` to
    ``features_dim`` units, then ReLU; SB3's MLP heads follow.
    """

    def __init__(self, observation_space: spaces.Box, features_dim: int = 128):
        super().__init__(observation_space, features_dim)
        self.linear = torch.nn.Sequential(torch.nn.Linear(observation_space.shape[0], features_dim), torch.nn.ReLU())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.linear(observations)
