"""The stacked Q-networks of independent DQN: every agent's policy and target network in a few tensors.

The ``"stacked"`` backend of :mod:`warehouse_rl.algorithms.q_networks` (the default).
Every agent has its own networks ``in -> hidden -> ReLU -> hidden -> ReLU ->
n_actions`` and its own optimiser state, nothing shared; for speed they are
held stacked, ``(n_agents, ...)`` per layer, and evaluated and trained together
with batched matrix products (``torch.baddbmm``). The backward pass of the
small MLP and the Adam update are written out over the stacked tensors, so
that one gradient step of every agent is about thirty tensor operations
instead of thirty per agent, each writing into preallocated tensors
(``benchmarks/dqn_speed.py`` times it against Stable-Baselines3). The
``"torch"`` backend (:mod:`warehouse_rl.algorithms.torch_q`) is the same algorithm the
plain way; ``tests/test_trainers_dqn.py`` checks that both agree.
"""

from __future__ import annotations

import numpy as np
import torch

from warehouse_rl.algorithms.checkpoints import CheckpointError
from warehouse_rl.algorithms.q_networks import ADAM_BETAS, ADAM_EPS, linear_init

_SMALLEST_NORMAL = float(np.finfo(np.float32).tiny)
"""The smallest normal float32, 2^-126."""


class StepBuffers:
    """Preallocated tensors of one batched pass and gradient step on minibatches of ``batch`` experiences.

    The forward tensors ``h1, h2 (2n, batch, hidden)``, ``q (2n, batch, A)``
    hold a pass of the ``2n`` stacked networks, policy networks first
    (:meth:`StackedQNetworks.targets`); a policy-only pass and the backward
    pass use the first ``n`` rows. Every step of that batch size writes into
    the same tensors, so that a step allocates nothing.
    """

    def __init__(self, n: int, batch: int, hidden: int, n_actions: int):
        self.h1 = torch.empty(2 * n, batch, hidden)
        self.h2 = torch.empty(2 * n, batch, hidden)
        self.q = torch.empty(2 * n, batch, n_actions)
        self.both_pass = (self.q, self.h1, self.h2)
        self.policy_pass = (self.q[:n], self.h1[:n], self.h2[:n])
        self.policy_hidden_t = (self.h1[:n].transpose(1, 2), self.h2[:n].transpose(1, 2))
        self.next_q = self.q[n:]
        self.next_q_max = torch.empty(n, batch)
        self.y = torch.empty(n, batch)
        self.q_taken = torch.empty(n, batch, 1)
        self.q_taken_flat = self.q_taken.view(n, batch)
        self.error = torch.empty(n, batch)
        self.error_col = self.error.view(n, batch, 1)
        self.d_q = torch.empty(n, batch, n_actions)
        self.d_h2 = torch.empty(n, batch, hidden)
        self.d_h1 = torch.empty(n, batch, hidden)
        self.active2 = torch.empty(n, batch, hidden)
        self.active1 = torch.empty(n, batch, hidden)
        """ReLU derivatives, ``h > 0`` as 1.0 or 0.0 (a float mask multiplies faster than a bool one)."""
        self.error_scale = torch.tensor(2.0 / batch)
        """The derivative of the mean square, ``2 / B``, as a tensor: a Python number in an operation
        costs torch a tensor of its own every step."""


class StackedQNetworks:
    """The policy and target networks of ``n`` agents, stacked, with their Adam or SGD state.

    Every buffer (weights, target weights, gradient, Adam's moments) is one
    float32 tensor ``(n, P)``: row ``i`` holds all ``P`` parameters of agent
    ``i``, so the optimiser is a handful of operations on whole buffers and
    restricting it to some agents is a broadcast ``(n, 1)`` mask.
    ``layers(buffer)`` gives the per-layer views ``W1 (n, in, h), b1 (n, 1, h),
    W2, b2, W3 (n, h, A), b3``. A training step writes into preallocated
    tensors (``out=`` and in-place operations on :class:`StepBuffers`, one per
    batch size), so its only cost is the arithmetic and the dispatch of each
    operation.
    """

    def __init__(self, n: int, n_in: int, hidden: int, n_actions: int, config, seed: int):
        self.n, self.n_in, self.hidden, self.n_actions = n, n_in, hidden, n_actions
        self.config = config
        self.shapes = [(n_in, hidden), (1, hidden), (hidden, hidden), (1, hidden), (hidden, n_actions),
                       (1, n_actions)]
        size = sum(a * b for a, b in self.shapes)
        both = torch.empty(2, n, size)
        self.params, self.target = both[0], both[1]
        self.both_layers = self.layers(both.view(2 * n, size))
        """Policy and target networks as one stack of ``2n`` (policy first): one pass evaluates both."""
        self.grad = torch.zeros(n, size)
        self.exp_avg = torch.zeros(n, size)
        self.exp_avg_sq = torch.zeros(n, size)
        self._work = (torch.empty(n, size), torch.empty(n, size))
        """Scratch ``(n, P)`` tensors of the optimiser step."""
        self._zero, self._beta2, self._eps, self._bias2_sqrt = (torch.tensor(x) for x in (0.0, ADAM_BETAS[1],
                                                                                         ADAM_EPS, 1.0))
        """Constants as float32 tensors: the values torch would make of the Python numbers, without
        making a tensor of each at every operation. ``_bias2_sqrt``: Adam's ``sqrt(1 - beta2^t)``."""
        self._bias2_sqrt_np = self._bias2_sqrt.numpy()
        """``_bias2_sqrt`` seen from numpy, to set it every step without a torch call."""
        self.updates = np.zeros(n, dtype=np.int64)
        """Optimiser steps taken, per agent (Adam's bias correction)."""
        self._uniform = True
        """Whether every agent has taken the same number of optimiser steps (``updates`` all equal)."""
        self.param_layers = self.layers(self.params)
        linear_init(self.param_layers, self.shapes, seed)
        self.target.copy_(self.params)
        self.np_layers = [layer.numpy() for layer in self.param_layers]
        self._agent_np_layers = [[layer[i, 0] if k % 2 else layer[i] for k, layer in enumerate(self.np_layers)]
                                 for i in range(n)]
        """Per agent ``[W1, b1, W2, b2, W3, b3]`` numpy views, biases flat, for :meth:`q_values`."""
        self._weights_t = (self.param_layers[2].transpose(1, 2), self.param_layers[4].transpose(1, 2))
        self._grad_parts, self._grad_cat = self._gradient_outputs()
        self._buffers: dict[int, StepBuffers] = {}
        self._passed = None
        """The minibatch whose policy pass :meth:`targets` left in the buffers (None: none stands)."""

    def layers(self, buffer):
        """Per-layer views of a buffer ``(n, P)``: ``[W1, b1, W2, b2, W3, b3]``, each ``(n, rows, cols)``."""
        views, offset = [], 0
        for a, b in self.shapes:
            views.append(buffer[:, offset:offset + a * b].unflatten(1, (a, b)))
            offset += a * b
        return views

    def _gradient_outputs(self):
        """Where the backward pass writes each layer's gradient, and what to concatenate into ``grad`` after.

        With one agent the layers' views of ``grad`` are contiguous and are
        written directly (nothing to concatenate, None); with several they are
        strided, so the gradients go to contiguous tensors first, then one
        ``cat`` fills ``grad``.
        """
        views = [g.squeeze(1) if k % 2 else g for k, g in enumerate(self.layers(self.grad))]
        if all(view.is_contiguous() for view in views):
            return views, None
        parts = [torch.empty(view.shape) for view in views]
        return parts, [part.flatten(1) for part in parts]

    @staticmethod
    def training():
        """The context of :meth:`targets` and :meth:`gradient_step`: inference mode, which spares every
        operation autograd's bookkeeping (nothing here needs autograd; the tensors that outlive a step
        are made outside it)."""
        return torch.inference_mode()

    def buffers(self, batch: int) -> StepBuffers:
        """The :class:`StepBuffers` of minibatches of ``batch`` (made at the first step of that size)."""
        buffers = self._buffers.get(batch)
        if buffers is None:
            with torch.inference_mode(False):  # ordinary tensors, usable outside training too
                buffers = StepBuffers(self.n, batch, self.hidden, self.n_actions)
            self._buffers[batch] = buffers
        return buffers

    def q_values(self, i: int, x: np.ndarray) -> np.ndarray:
        """Agent ``i``'s policy-network Q-values for one flat float32 observation (numpy, no torch call)."""
        w1, b1, w2, b2, w3, b3 = self._agent_np_layers[i]
        h = np.maximum(x @ w1 + b1, 0.0)
        h = np.maximum(h @ w2 + b2, 0.0)
        return h @ w3 + b3

    def q_values_batch(self, agents: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Q-values ``(m, A)`` of agent ``agents[j]``'s policy network for flat float32 observation ``x[j]``.

        One stacked product per layer (numpy): each row is the same
        vector-matrix product as :meth:`q_values`, so the same bits.
        """
        w1, b1, w2, b2, w3, b3 = (layer[agents] for layer in self.np_layers)
        h = np.maximum(x[:, None] @ w1 + b1, 0.0)
        h = np.maximum(h @ w2 + b2, 0.0)
        return (h @ w3 + b3)[:, 0]

    def forward(self, layers, x, out=None):
        """Q-values ``(rows, B, A)`` of a batch ``x`` ``(rows, B, in)``, and the hidden activations.

        ``out``: tensors ``(q, h1, h2)`` to write them into (None: new ones).
        """
        w1, b1, w2, b2, w3, b3 = layers
        if out is None:
            rows, batch = x.shape[:2]
            out = (torch.empty(rows, batch, self.n_actions), torch.empty(rows, batch, self.hidden),
                   torch.empty(rows, batch, self.hidden))
        q, h1, h2 = out
        torch.baddbmm(b1, x, w1, out=h1).relu_()
        torch.baddbmm(b2, h1, w2, out=h2).relu_()
        torch.baddbmm(b3, h2, w3, out=q)
        return out

    def targets(self, batch) -> torch.Tensor:
        """Targets ``y = r + gamma * (1 - done) * max_a' Q_target(s', a')`` ``(n, B)`` of a :class:`Minibatch`.

        One batched pass evaluates the target networks on ``s'`` and the policy
        networks on ``s``; a :meth:`gradient_step` on ``batch.obs`` next uses
        that pass. ``y`` lives in :meth:`buffers` of ``B``: the next call overwrites it.
        """
        buffers = self.buffers(batch.size)
        self.forward(self.both_layers, batch.both_obs, buffers.both_pass)
        torch.amax(buffers.next_q, 2, out=buffers.next_q_max)
        torch.addcmul(batch.reward, batch.not_done, buffers.next_q_max, value=self.config.gamma, out=buffers.y)
        self._passed = batch
        return buffers.y

    def gradient_step(self, obs, action, y, mask) -> None:
        """One optimiser step per agent in ``mask`` on the mean of ``(y - Q(s, a))^2`` over its batch.

        ``obs (n, B, in)``, ``action (n, B, 1)`` int64, ``y (n, B)``; ``mask``:
        bool ``(n,)`` (numpy or torch) of the agents that learn, or None for all.
        """
        buffers = self.buffers(obs.shape[1])
        batch, self._passed = self._passed, None
        if batch is not None and obs is batch.obs:  # the policy's pass of :meth:`targets` stands
            self._backward(batch.obs_t, action, y, buffers.policy_pass, buffers.policy_hidden_t, buffers)
        else:
            q, h1, h2 = self.forward(self.param_layers, obs, buffers.policy_pass)
            self._backward(obs.transpose(1, 2), action, y, (q, h1, h2), (h1.transpose(1, 2), h2.transpose(1, 2)),
                           buffers)
        self._optimizer_step(None if mask is None else np.asarray(mask))

    def _backward(self, obs_t, action, y, policy_pass, hidden_t, buffers: StepBuffers) -> None:
        """The gradient of the mean of ``(y - Q(s, a))^2`` over each agent's batch, into ``grad``.

        ``obs_t (n, in, B)``: the batch transposed; ``policy_pass``: ``(q, h1,
        h2)`` of the policy networks on it; ``hidden_t``: ``h1`` and ``h2``
        transposed.
        """
        b = buffers
        q, h1, h2 = policy_pass
        h1_t, h2_t = hidden_t
        w2_t, w3_t = self._weights_t
        g_w1, g_b1, g_w2, g_b2, g_w3, g_b3 = self._grad_parts
        torch.gather(q, 2, action, out=b.q_taken)
        torch.sub(b.q_taken_flat, y, out=b.error).mul_(b.error_scale)
        b.d_q.zero_().scatter_(2, action, b.error_col)
        torch.bmm(b.d_q, w3_t, out=b.d_h2).mul_(torch.gt(h2, self._zero, out=b.active2))
        torch.bmm(b.d_h2, w2_t, out=b.d_h1).mul_(torch.gt(h1, self._zero, out=b.active1))
        torch.bmm(obs_t, b.d_h1, out=g_w1)
        torch.sum(b.d_h1, 1, out=g_b1)
        torch.bmm(h1_t, b.d_h2, out=g_w2)
        torch.sum(b.d_h2, 1, out=g_b2)
        torch.bmm(h2_t, b.d_q, out=g_w3)
        torch.sum(b.d_q, 1, out=g_b3)
        if self._grad_cat is not None:
            torch.cat(self._grad_cat, 1, out=self.grad)

    def _optimizer_step(self, mask) -> None:
        """Adam (torch's single-tensor formula) or SGD on the agents in ``mask`` (None: all)."""
        if mask is None:
            self.updates += 1
            if self._uniform:
                self._step_all(int(self.updates[0]))
                return
            learning = np.ones(self.n, dtype=bool)
        else:
            learning = mask
            self.updates += learning
            self._uniform = bool(self.updates.min() == self.updates.max())
        self._step_some(learning)

    def _step_all(self, t: int) -> None:
        """The optimiser step of every agent, all at their ``t``-th step."""
        lr, grad, params = self.config.alpha, self.grad, self.params
        if self.config.optimizer == "sgd":
            params.add_(grad, alpha=-lr)
            return
        beta1, beta2 = ADAM_BETAS
        m, v, denom = self.exp_avg, self.exp_avg_sq, self._work[0]
        self._bias2_sqrt_np[()] = (1 - beta2 ** t) ** 0.5
        m.lerp_(grad, 1 - beta1)
        v.mul_(self._beta2).addcmul_(grad, grad, value=1 - beta2)
        self._adam_denominator(v, denom).div_(self._bias2_sqrt).add_(self._eps)
        params.addcdiv_(m, denom, value=-lr / (1 - beta1 ** t))

    def _step_some(self, learning: np.ndarray) -> None:
        """The optimiser step of the agents in ``learning`` (bool ``(n,)``), each at its own step count."""
        lr, grad, params = self.config.alpha, self.grad, self.params
        selected = torch.from_numpy(learning.astype(np.float32)).unsqueeze(1)
        if self.config.optimizer == "sgd":
            params.addcmul_(grad, selected, value=-lr)
            return
        beta1, beta2 = ADAM_BETAS
        m, v, (work, denom) = self.exp_avg, self.exp_avg_sq, self._work
        t = np.maximum(self.updates, 1)
        bias2_sqrt = torch.from_numpy(((1 - beta2 ** t) ** 0.5).astype(np.float32)).unsqueeze(1)
        step_size = torch.from_numpy((lr / (1 - beta1 ** t)).astype(np.float32)).unsqueeze(1) * selected
        m.addcmul_(selected, torch.sub(grad, m, out=work), value=1 - beta1)
        v.addcmul_(selected, torch.mul(v, -(1 - beta2), out=work).addcmul_(grad, grad, value=1 - beta2))
        self._adam_denominator(v, denom).div_(bias2_sqrt).add_(self._eps)
        params.addcmul_(torch.div(m, denom, out=work), step_size, value=-1)

    @staticmethod
    def _adam_denominator(v: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        """``sqrt(v)`` into ``out``, with ``v`` first raised to the smallest normal float32.

        torch's vectorised square root is some 20 times slower on zeros and
        subnormals than on other numbers, and ``v`` is mostly zeros where an
        input is always 0 (the empty cells of a large grid). The result is the
        same bit for bit: Adam adds ``eps = 1e-8`` to ``sqrt(v) / sqrt(1 -
        beta2^t)``, and for any ``v`` below that float (1.2e-38) the quotient is
        under 4e-18, far below half a unit in the last place of ``eps``
        (4.4e-16), so the sum is ``eps`` either way.
        """
        return torch.clamp(v, min=_SMALLEST_NORMAL, out=out).sqrt_()

    def sync(self, mask: np.ndarray) -> None:
        """Copy the policy weights of the agents in ``mask`` (bool ``(n,)``) into their target networks."""
        self.target.copy_(torch.where(torch.from_numpy(mask).unsqueeze(1), self.params, self.target))

    def state_dict(self) -> dict:
        return {"params": self.params.clone(), "target": self.target.clone(), "exp_avg": self.exp_avg.clone(),
                "exp_avg_sq": self.exp_avg_sq.clone(), "updates": torch.from_numpy(self.updates.copy())}

    def load_state_dict(self, state: dict) -> None:
        for name in ("params", "target", "exp_avg", "exp_avg_sq"):
            buffer = getattr(self, name)
            if state[name].shape != buffer.shape:
                raise CheckpointError(
                    f"its {name} has shape {tuple(state[name].shape)}, this env's networks need "
                    f"{tuple(buffer.shape)}: load it with the env (and config) it was trained with"
                )
            buffer.copy_(state[name])
        self.updates[:] = state["updates"].numpy()
        self._uniform = bool(self.updates.min() == self.updates.max())
