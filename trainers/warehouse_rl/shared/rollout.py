"""PPO's rollout buffers with minibatches gathered in torch: the same samples, one copy instead of two.

SB3's buffers gather each minibatch with numpy (a copy) and then copy it
again into a new tensor (``to_torch``). For the shared policy's wide feature
vectors that second copy is a sizeable share of an update. The buffers here
view the flattened rollout as tensors once per rollout (``torch.from_numpy``,
no copy) and gather each minibatch from them: the same indices (drawn by
SB3's ``get`` from numpy's global generator), the same values, so training
is bit for bit the same.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from stable_baselines3.common.buffers import RolloutBuffer
from stable_baselines3.common.type_aliases import RolloutBufferSamples

_FIELDS = ("observations", "actions", "values", "log_probs", "advantages", "returns")


class _TorchGather:
    """Minibatches gathered from tensor views of the flattened rollout (built at the first minibatch)."""

    _views: dict[str, torch.Tensor] | None = None

    def reset(self) -> None:
        super().reset()
        self._views = None

    def _gather(self, batch_inds: np.ndarray, fields: tuple[str, ...]) -> list[torch.Tensor]:
        if self._views is None:
            self._views = {name: torch.from_numpy(self.__dict__[name]) for name in fields}
        index = torch.from_numpy(batch_inds)
        return [self._views[name].index_select(0, index).to(self.device) for name in fields]


class TorchRolloutBuffer(_TorchGather, RolloutBuffer):
    """SB3's ``RolloutBuffer`` (PPO), minibatches gathered in torch."""

    def _get_samples(self, batch_inds: np.ndarray, env=None) -> RolloutBufferSamples:
        observations, actions, values, log_probs, advantages, returns = self._gather(batch_inds, _FIELDS)
        return RolloutBufferSamples(observations, actions, values.flatten(), log_probs.flatten(),
                                    advantages.flatten(), returns.flatten())


@functools.cache
def maskable_rollout_buffer() -> type:
    """sb3-contrib's ``MaskableRolloutBuffer`` (``MaskablePPO``), minibatches gathered in torch.

    A function, so that sb3-contrib is imported only by those who mask.
    """
    from sb3_contrib.common.maskable.buffers import MaskableRolloutBuffer, MaskableRolloutBufferSamples

    class TorchMaskableRolloutBuffer(_TorchGather, MaskableRolloutBuffer):
        def _get_samples(self, batch_inds: np.ndarray, env=None) -> MaskableRolloutBufferSamples:
            observations, actions, values, log_probs, advantages, returns, masks = self._gather(
                batch_inds, (*_FIELDS, "action_masks"))
            return MaskableRolloutBufferSamples(observations, actions, values.flatten(), log_probs.flatten(),
                                                advantages.flatten(), returns.flatten(),
                                                masks.reshape(-1, self.mask_dims))

    return TorchMaskableRolloutBuffer
