"""The Q-networks of independent DQN behind one small interface, and the backends that implement it.

A backend holds, for ``n`` agents, each agent's policy network, target
network and optimiser state (nothing shared between agents), and offers:

- ``q_values(i, x)``: agent ``i``'s policy-network Q-values of one flat
  float32 observation (numpy in, numpy out), to act;
- ``q_values_batch(agents, x)``: the Q-values ``(m, A)`` of agent
  ``agents[j]`` for observation ``x[j]`` of ``x (m, in)``, each row the bits
  of ``q_values`` (the stacked backend: one product per layer), for ``predict``;
- ``targets(batch)``: ``y = r + gamma * (1 - done) * max_a' Q_target(s', a')``
  ``(n, B)`` of a :class:`warehouse_rl.algorithms.replay.Minibatch`, from the target networks;
- ``gradient_step(obs, action, y, mask)``: the loss, the mean of
  ``(y - Q(s, a))^2`` over each agent's batch, and one optimiser step of
  every agent in ``mask`` (bool ``(n,)``, None for all);
- ``sync(mask)``: copy the policy networks of the agents in ``mask`` into their
  target networks;
- ``training()``: the context that ``targets`` and ``gradient_step`` run in
  (the stacked backend's inference mode; nothing for the torch backend);
- ``state_dict()`` and ``load_state_dict(state)`` for checkpoints.

:data:`BACKENDS` names them: ``"stacked"`` (:mod:`warehouse_rl.algorithms.stacked_q`, the
default: every agent's networks in a few tensors, trained together) and
``"torch"`` (:mod:`warehouse_rl.algorithms.torch_q`: ``torch.nn.Linear``, autograd and
``torch.optim``, one agent at a time). From the same seed both start from the
same weights and take the same steps, to float32 rounding.
"""

from __future__ import annotations

import importlib

ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8
"""Adam's constants (torch's defaults), the same in both backends."""

BACKENDS = {"stacked": "warehouse_rl.algorithms.stacked_q:StackedQNetworks",
            "torch": "warehouse_rl.algorithms.torch_q:TorchQNetworks"}
"""Backend name -> ``"module:Class"``, imported when first used (both need torch)."""


def make_networks(backend: str, n: int, n_in: int, hidden: int, n_actions: int, config, seed: int):
    """The networks of ``n`` agents from the named backend, initialised from ``seed``."""
    module, cls = BACKENDS[backend].split(":")
    return getattr(importlib.import_module(module), cls)(n, n_in, hidden, n_actions, config, seed)


def linear_init(layers, shapes, seed: int) -> None:
    """``torch.nn.Linear``'s default initialisation of stacked layers, drawn in one fixed order.

    ``layers``: ``[W1, b1, W2, b2, W3, b3]``, each ``(n, rows, cols)`` with
    ``shapes`` the ``(rows, cols)`` of each; weights and biases of layer ``k``
    uniform in ``+-1/sqrt(fan_in)``, agent by agent, from one ``torch.Generator``.
    """
    import torch

    gen = torch.Generator().manual_seed(seed)
    for k in range(0, len(layers), 2):
        bound = 1.0 / shapes[k][0] ** 0.5
        for agent in range(layers[k].shape[0]):
            for view in (layers[k], layers[k + 1]):
                view[agent].uniform_(-bound, bound, generator=gen)
