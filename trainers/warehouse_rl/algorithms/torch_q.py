"""The plain Q-networks of independent DQN: per agent a ``torch.nn`` network, autograd and ``torch.optim``.

The ``"torch"`` backend of :mod:`warehouse_rl.algorithms.q_networks` (``DQNConfig(backend="torch")``):
the report's Algorithm 2 written the way a textbook would, one agent at a
time, as the reference that the stacked backend (:mod:`warehouse_rl.algorithms.stacked_q`)
is checked against. It starts from the same weights as the stacked backend for
the same seed, and takes the same steps to float32 rounding; it is several
times slower.
"""

from __future__ import annotations

import contextlib
import copy

import numpy as np
import torch

from warehouse_rl.algorithms.checkpoints import CheckpointError
from warehouse_rl.algorithms.q_networks import ADAM_BETAS, ADAM_EPS, linear_init


class TorchQNetworks:
    """Per agent: ``Linear(in, h), ReLU, Linear(h, h), ReLU, Linear(h, A)``, its target copy and its optimiser."""

    def __init__(self, n: int, n_in: int, hidden: int, n_actions: int, config, seed: int):
        self.config, self.n_actions = config, n_actions
        shapes = [(n_in, hidden), (1, hidden), (hidden, hidden), (1, hidden), (hidden, n_actions), (1, n_actions)]
        initial = [torch.empty(n, a, b) for a, b in shapes]
        linear_init(initial, shapes, seed)
        self.policy, self.target, self.optimizers = [], [], []
        for i in range(n):
            net = torch.nn.Sequential(torch.nn.Linear(n_in, hidden), torch.nn.ReLU(),
                                      torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
                                      torch.nn.Linear(hidden, n_actions))
            with torch.no_grad():
                for linear, w, b in zip(net[0::2], initial[0::2], initial[1::2]):
                    linear.weight.copy_(w[i].T)
                    linear.bias.copy_(b[i, 0])
            self.policy.append(net)
            self.target.append(copy.deepcopy(net))
            if config.optimizer == "adam":
                self.optimizers.append(torch.optim.Adam(net.parameters(), lr=config.alpha, betas=ADAM_BETAS,
                                                        eps=ADAM_EPS, foreach=False))
            else:
                self.optimizers.append(torch.optim.SGD(net.parameters(), lr=config.alpha))

    @staticmethod
    def training():
        """The context of training: nothing to set (autograd stays on)."""
        return contextlib.nullcontext()

    def q_values(self, i: int, x: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.policy[i](torch.from_numpy(x)).numpy()

    def q_values_batch(self, agents: np.ndarray, x: np.ndarray) -> np.ndarray:
        out = np.empty((len(agents), self.n_actions), dtype=np.float32)
        for j, i in enumerate(agents):  # separate networks: one forward each
            out[j] = self.q_values(i, x[j])
        return out

    def targets(self, batch) -> torch.Tensor:
        with torch.no_grad():
            next_q = torch.stack([target(s) for target, s in zip(self.target, batch.next_obs)]).amax(2)
            return torch.addcmul(batch.reward, batch.not_done, next_q, value=self.config.gamma)

    def gradient_step(self, obs, action, y, mask) -> None:
        for i in range(len(self.policy)) if mask is None else np.flatnonzero(np.asarray(mask)):
            q = self.policy[i](obs[i]).gather(1, action[i]).squeeze(1)
            loss = torch.nn.functional.mse_loss(q, y[i])
            self.optimizers[i].zero_grad()
            loss.backward()
            self.optimizers[i].step()

    def sync(self, mask: np.ndarray) -> None:
        for i in np.flatnonzero(mask):
            self.target[i].load_state_dict(self.policy[i].state_dict())

    def state_dict(self) -> dict:
        return {name: [part.state_dict() for part in getattr(self, name)]
                for name in ("policy", "target", "optimizers")}

    def load_state_dict(self, state: dict) -> None:
        for name in ("policy", "target", "optimizers"):
            parts = getattr(self, name)
            if len(state[name]) != len(parts):
                raise CheckpointError(f"it holds {len(state[name])} agents' {name}, this env has {len(parts)}")
            for part, saved in zip(parts, state[name]):
                try:
                    part.load_state_dict(saved)
                except (RuntimeError, ValueError) as err:
                    raise CheckpointError(
                        f"its {name} do not fit this env's networks ({str(err).splitlines()[0]}): load it "
                        "with the env (and config) it was trained with") from None
