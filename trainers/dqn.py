"""Independent DQN (the report's Algorithm 2): per agent a policy and a target network and a replay memory.

Every agent has its own networks ``in -> hidden -> ReLU -> hidden -> ReLU ->
n_actions`` (the report: hidden = 24), its own replay memory and its own
optimiser state; nothing is shared. For speed, the agents' networks are held
stacked, ``(n_agents, ...)`` per layer, and evaluated and trained together with
batched matrix products (``torch.baddbmm``); the backward pass of the small
MLP and the Adam update are written out over the stacked tensors, so that one
gradient step of every agent is about thirty tensor operations instead of
thirty per agent, each writing into preallocated tensors
(``benchmarks/dqn_speed.py`` times it against Stable-Baselines3).
``tests/test_trainers_dqn.py`` checks this against a per-agent reference built
from ``torch.nn.Linear``, autograd and ``torch.optim.Adam``.

Update schedule (one gradient step per move, as the report's Algorithm 2):
at an agent's turn, ``last()`` completes its previous transition, which is
stored in its memory; the agent picks its next action; then it takes
``gradient_steps`` gradient steps on minibatches of ``batch_size``
experiences sampled uniformly (with replacement) from its memory, once the
memory holds ``learning_starts`` experiences. That gradient step only has to
happen before the agent's next action, since no other agent touches its
networks, memory or generator; so the steps of all agents of a cycle are
taken together, just before the first of them acts again (or at the end of
the episode), with results identical to taking them one agent at a time.
Every ``target_sync`` stored transitions of an agent, its target network is
set to its policy network.

Loss: the mean over the minibatch of ``(y - Q(s, a))^2``, with
``y = r`` for terminal ``s'`` and ``y = r + gamma * max_a' Q_target(s', a')``
otherwise (a truncated episode bootstraps). ``per_sample=True`` is the
report's literal reading: one gradient step per experience of the minibatch,
in order, all with targets from the same target network.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from warehouse_rl.files import atomic_file
from warehouse_rl.independent import (
    UNREADABLE,
    CheckpointError,
    IndependentLearner,
    LearnerConfig,
    check_checkpoint_path,
    check_choice,
    check_int,
)

OPTIMIZERS = ("adam", "sgd")
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


@dataclass(frozen=True, kw_only=True)
class DQNConfig(LearnerConfig):
    """Independent DQN: Table II's parameters (inherited, ``alpha`` the optimiser's learning rate) and the rest."""

    hidden: int = 24
    """Width of both hidden layers (the report: 24)."""
    batch_size: int = 32
    """B, experiences sampled per gradient step (Table II)."""
    target_sync: int = 50
    """C, an agent's target network copies its policy network every C of its steps (Table II)."""
    memory: int = 10_000
    """Replay memory capacity per agent (our choice; the report gives none); the oldest go first."""
    learning_starts: int = 32
    """An agent starts its gradient steps once its memory holds this many experiences (our choice)."""
    gradient_steps: int = 1
    """Gradient steps per move of an agent (the report: 1)."""
    combined_replay: bool = False
    """True: every minibatch holds the agent's newest experience in place of its
    last uniform draw (combined experience replay, Zhang and Sutton 2017), so a
    robot stuck in one state learns from it at every step. False: the report's
    uniform draws only."""
    per_sample: bool = False
    """False: one gradient step on the minibatch's mean loss (standard DQN). True:
    the report's literal reading, one gradient step per experience (B steps)."""
    optimizer: Literal["adam", "sgd"] = "adam"
    """``"adam"`` (torch's defaults, betas 0.9/0.999, eps 1e-8) or plain ``"sgd"``.
    The report says "gradient descent step"; its learning rate 0.001 is Adam's default."""

    def __post_init__(self):
        super().__post_init__()
        for name in ("hidden", "batch_size", "target_sync", "memory", "learning_starts", "gradient_steps"):
            check_int(name, getattr(self, name), minimum=1)
        for name in ("per_sample", "combined_replay"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_choice("optimizer", self.optimizer, OPTIMIZERS)
        if self.learning_starts > self.memory:
            raise ValueError(
                f"learning_starts={self.learning_starts} exceeds memory={self.memory}: "
                "training would never start"
            )


class StepBuffers:
    """Preallocated tensors of one batched pass and gradient step on minibatches of ``batch`` experiences.

    The forward tensors ``h1, h2 (2n, batch, hidden)``, ``q (2n, batch, A)``
    hold a pass of the ``2n`` stacked networks, policy networks first
    (:meth:`StackedQNetworks.targets`); a policy-only pass and the backward
    pass use the first ``n`` rows. Every step of that batch size writes into
    the same tensors, so that a step allocates nothing.
    """

    def __init__(self, torch, n: int, batch: int, hidden: int, n_actions: int):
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

    def __init__(self, n: int, n_in: int, hidden: int, n_actions: int, config: DQNConfig, seed: int):
        import torch

        self.torch = torch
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
        self._init(seed)
        self.target.copy_(self.params)
        self.np_layers = [layer.numpy() for layer in self.param_layers]
        self._agent_np_layers = [[layer[i, 0] if k % 2 else layer[i] for k, layer in enumerate(self.np_layers)]
                                 for i in range(n)]
        """Per agent ``[W1, b1, W2, b2, W3, b3]`` numpy views, biases flat, for :meth:`q_values`."""
        self._weights_t = (self.param_layers[2].transpose(1, 2), self.param_layers[4].transpose(1, 2))
        self._grad_parts, self._grad_cat = self._gradient_outputs()
        self._buffers: dict[int, StepBuffers] = {}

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
        parts = [self.torch.empty(view.shape) for view in views]
        return parts, [part.flatten(1) for part in parts]

    def _init(self, seed: int) -> None:
        """``torch.nn.Linear``'s default: weights and biases uniform in +-1/sqrt(fan_in), per agent."""
        gen = self.torch.Generator().manual_seed(seed)
        views = self.param_layers
        for k in range(0, len(views), 2):
            bound = 1.0 / self.shapes[k][0] ** 0.5
            for agent in range(self.n):
                for view in (views[k], views[k + 1]):
                    view[agent].uniform_(-bound, bound, generator=gen)

    def buffers(self, batch: int) -> StepBuffers:
        """The :class:`StepBuffers` of minibatches of ``batch`` (made at the first step of that size)."""
        buffers = self._buffers.get(batch)
        if buffers is None:
            with self.torch.inference_mode(False):  # ordinary tensors, usable outside training too
                buffers = StepBuffers(self.torch, self.n, batch, self.hidden, self.n_actions)
            self._buffers[batch] = buffers
        return buffers

    def q_values(self, i: int, x: np.ndarray) -> np.ndarray:
        """Agent ``i``'s policy-network Q-values for one flat float32 observation (numpy, no torch call)."""
        w1, b1, w2, b2, w3, b3 = self._agent_np_layers[i]
        h = np.maximum(x @ w1 + b1, 0.0)
        h = np.maximum(h @ w2 + b2, 0.0)
        return h @ w3 + b3

    def forward(self, layers, x, out=None):
        """Q-values ``(rows, B, A)`` of a batch ``x`` ``(rows, B, in)``, and the hidden activations.

        ``out``: tensors ``(q, h1, h2)`` to write them into (None: new ones).
        """
        w1, b1, w2, b2, w3, b3 = layers
        torch = self.torch
        if out is None:
            rows, batch = x.shape[:2]
            out = (torch.empty(rows, batch, self.n_actions), torch.empty(rows, batch, self.hidden),
                   torch.empty(rows, batch, self.hidden))
        q, h1, h2 = out
        torch.baddbmm(b1, x, w1, out=h1).relu_()
        torch.baddbmm(b2, h1, w2, out=h2).relu_()
        torch.baddbmm(b3, h2, w3, out=q)
        return out

    def targets(self, both_obs, reward, not_done):
        """Targets ``y = r + gamma * (1 - done) * max_a' Q_target(s', a')`` ``(n, B)``, and the policy's pass.

        ``both_obs (2n, B, in)``: the observations ``s`` of the ``n`` agents'
        minibatches, then their next observations ``s'``; one batched pass
        evaluates the policy networks on ``s`` and the target networks on ``s'``.
        The results live in :meth:`buffers` of ``B``: the next call overwrites them.
        """
        buffers = self.buffers(both_obs.shape[1])
        self.forward(self.both_layers, both_obs, buffers.both_pass)
        self.torch.amax(buffers.next_q, 2, out=buffers.next_q_max)
        self.torch.addcmul(reward, not_done, buffers.next_q_max, value=self.config.gamma, out=buffers.y)
        return buffers.y, buffers.policy_pass

    def minibatch_step(self, batch: Minibatch, mask) -> None:
        """:meth:`targets` and :meth:`gradient_step` on ``batch`` (one forward pass for both)."""
        y, policy_pass = self.targets(batch.both_obs, batch.reward, batch.not_done)
        buffers = self._buffers[batch.size]
        self._backward(batch.obs_t, batch.action, y, policy_pass, buffers.policy_hidden_t, buffers)
        self._optimizer_step(mask)

    def gradient_step(self, obs, action, y, mask, policy_pass=None):
        """One optimiser step per agent in ``mask`` on the mean of ``(y - Q(s, a))^2`` over its batch.

        ``obs (n, B, in)``, ``action (n, B, 1)`` int64, ``y (n, B)``; ``mask``:
        a bool tensor ``(n,)`` of the agents that learn, or None for all;
        ``policy_pass``: the policy networks' pass on ``obs`` if already made.
        """
        buffers = self.buffers(obs.shape[1])
        if policy_pass is None:
            policy_pass = self.forward(self.param_layers, obs, buffers.policy_pass)
        _, h1, h2 = policy_pass
        self._backward(obs.transpose(1, 2), action, y, policy_pass, (h1.transpose(1, 2), h2.transpose(1, 2)),
                       buffers)
        self._optimizer_step(mask)

    def _backward(self, obs_t, action, y, policy_pass, hidden_t, buffers: StepBuffers) -> None:
        """The gradient of the mean of ``(y - Q(s, a))^2`` over each agent's batch, into ``grad``.

        ``obs_t (n, in, B)``: the batch transposed; ``policy_pass``: ``(q, h1,
        h2)`` of the policy networks on it; ``hidden_t``: ``h1`` and ``h2``
        transposed.
        """
        torch, b = self.torch, buffers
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
            learning = mask.numpy()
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
        self.torch.sqrt(v, out=denom).div_(self._bias2_sqrt).add_(self._eps)
        params.addcdiv_(m, denom, value=-lr / (1 - beta1 ** t))

    def _step_some(self, learning: np.ndarray) -> None:
        """The optimiser step of the agents in ``learning`` (bool ``(n,)``), each at its own step count."""
        torch, lr, grad, params = self.torch, self.config.alpha, self.grad, self.params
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
        torch.sqrt(v, out=denom).div_(bias2_sqrt).add_(self._eps)
        params.addcmul_(torch.div(m, denom, out=work), step_size, value=-1)

    def sync(self, mask) -> None:
        """Copy the policy weights of the agents in ``mask`` (bool ``(n,)``) into their target networks."""
        self.target.copy_(self.torch.where(mask.unsqueeze(1), self.params, self.target))

    def state_dict(self) -> dict:
        return {"params": self.params.clone(), "target": self.target.clone(), "exp_avg": self.exp_avg.clone(),
                "exp_avg_sq": self.exp_avg_sq.clone(), "updates": self.torch.from_numpy(self.updates.copy())}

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


class Minibatch:
    """The minibatches of one gradient step of all agents: numpy arrays, and torch tensors sharing their memory.

    ``both_obs (2n, B, in)``: the observations ``s`` of the ``n`` agents'
    experiences, then their next observations ``s'``; ``action (n, B, 1)``,
    ``reward (n, B)``, ``not_done (n, B)``. Replay sampling writes the numpy
    side (:attr:`flat`), the networks read the tensors.
    """

    FIELDS = ("obs", "next_obs", "action", "reward", "not_done")
    """The replay memory's arrays, in the order of :attr:`flat`."""

    def __init__(self, n: int, batch: int, n_in: int):
        import torch

        self.size = batch
        both_obs = np.zeros((2 * n, batch, n_in), dtype=np.float32)
        action = np.zeros((n, batch, 1), dtype=np.int64)
        reward = np.zeros((n, batch), dtype=np.float32)
        not_done = np.zeros((n, batch), dtype=np.float32)
        self.flat = (both_obs[:n].reshape(n * batch, n_in), both_obs[n:].reshape(n * batch, n_in),
                     action.reshape(n * batch), reward.reshape(n * batch), not_done.reshape(n * batch))
        """Views with one row per experience (agent ``i``'s ``j``-th is row ``i * B + j``), as :attr:`FIELDS`."""
        self.both_obs, self.action, self.reward, self.not_done = (
            torch.from_numpy(a) for a in (both_obs, action, reward, not_done))
        self.obs = self.both_obs[:n]
        self.obs_t = self.obs.transpose(1, 2)


class ReplayMemory:
    """Per-agent ring buffers of experiences, preallocated numpy arrays ``(n_agents, capacity, ...)``."""

    def __init__(self, n: int, capacity: int, n_in: int):
        self.capacity = capacity
        self.obs = np.zeros((n, capacity, n_in), dtype=np.float32)
        self.next_obs = np.zeros((n, capacity, n_in), dtype=np.float32)
        self.action = np.zeros((n, capacity), dtype=np.int64)
        self.reward = np.zeros((n, capacity), dtype=np.float32)
        self.not_done = np.zeros((n, capacity), dtype=np.float32)
        self.size = np.zeros(n, dtype=np.int64)
        self.added = np.zeros(n, dtype=np.int64)
        """Experiences ever stored, per agent (the ring position is ``added % capacity``)."""
        self.flat = tuple(getattr(self, name).reshape(n * capacity, *getattr(self, name).shape[2:])
                          for name in Minibatch.FIELDS)
        """Views of the arrays of :attr:`Minibatch.FIELDS` with one row per slot: agent ``i``'s slot ``k``
        is row ``i * capacity + k``."""

    def add(self, i: int, obs, action: int, reward: float, next_obs, terminal: bool) -> None:
        k = self.added[i] % self.capacity
        self.obs[i, k] = obs
        self.next_obs[i, k] = next_obs
        self.action[i, k] = action
        self.reward[i, k] = reward
        self.not_done[i, k] = 0.0 if terminal else 1.0
        self.added[i] += 1
        self.size[i] = min(self.size[i] + 1, self.capacity)

    def state_dict(self) -> dict:
        import torch

        used = int(self.size.max())
        return {name: torch.from_numpy(getattr(self, name)[:, :used].copy())
                for name in ("obs", "next_obs", "action", "reward", "not_done")} | {
            "size": torch.from_numpy(self.size.copy()), "added": torch.from_numpy(self.added.copy())}

    def load_state_dict(self, state: dict) -> None:
        used = state["obs"].shape[1]
        if used > self.capacity or state["obs"].shape[2] != self.obs.shape[2]:
            raise CheckpointError("its replay memory does not fit this config's memory or this env")
        for name in ("obs", "next_obs", "action", "reward", "not_done"):
            getattr(self, name)[:, :used] = state[name].numpy()
        self.size[:] = state["size"].numpy()
        self.added[:] = state["added"].numpy()


class DQNLearner(IndependentLearner):
    """Independent DQN on any PettingZoo AEC env with discrete actions and Box observations.

    All agents must share one observation shape and one number of actions (the
    networks are stacked). ``DQNLearner(env, config=DQNConfig(), seed=0)``;
    then ``learn``, ``predict``, ``evaluate``, ``save`` and
    ``DQNLearner.load(path, env)``.
    """

    Config = DQNConfig
    algorithm = "dqn"
    checkpoint_suffix = ".pt"

    def __init__(self, env, config: DQNConfig | None = None, *, seed: int = 0):
        super().__init__(env, config, seed=seed)
        shapes = {tuple(env.observation_space(a).shape) for a in self.agents}
        if len(shapes) > 1 or len(set(self.n_actions)) > 1:
            raise ValueError(
                "independent DQN stacks the agents' networks, so all agents need one observation shape "
                f"and one number of actions; got shapes {sorted(shapes)} and actions {self.n_actions}"
            )
        n, config = len(self.agents), self.config
        self.n_in = int(np.prod(next(iter(shapes))))
        self.nets = StackedQNetworks(n, self.n_in, config.hidden, self.n_actions[0], config, self._torch_seed)
        self.memory = ReplayMemory(n, config.memory, self.n_in)
        self._pending = np.zeros(n, dtype=bool)
        self._everyone = np.arange(n)
        self._rows = np.zeros((n, config.batch_size), dtype=np.int64)
        """The replay rows (of :attr:`ReplayMemory.flat`) of the next minibatches."""
        self._minibatch = Minibatch(n, config.batch_size, self.n_in)

    def _vector(self, observation) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32).reshape(self.n_in)

    def _greedy(self, i: int, observation, rng: np.random.Generator) -> int:
        return int(self.nets.q_values(i, self._vector(observation)).argmax())

    def _transition(self, i, obs, action, reward, next_obs, terminal) -> None:
        if self._pending[i]:
            self._flush()
        self.memory.add(i, self._vector(obs), action, reward, self._vector(next_obs), terminal)
        self._pending[i] = True

    def _flush(self) -> None:
        """The deferred gradient steps and target syncs of every agent with a new transition."""
        pending = self._pending
        if not np.count_nonzero(pending):
            return
        memory, config = self.memory, self.config
        learning = pending & (memory.size >= config.learning_starts)
        learners = np.count_nonzero(learning)
        if learners == len(self.agents):
            self._learn(self._everyone, None)
        elif learners:
            self._learn(np.flatnonzero(learning), self.nets.torch.from_numpy(learning.copy()))
        sync = pending & (memory.added % config.target_sync == 0)
        if np.count_nonzero(sync):
            self.nets.sync(self.nets.torch.from_numpy(sync))
        pending.fill(False)

    def _learn(self, agents: np.ndarray, mask) -> None:
        """The gradient steps of ``agents`` (``mask``: them as a bool tensor, None for all).

        In inference mode: no autograd here, and it spares every operation
        autograd's bookkeeping (the tensors that outlive a step are made outside).
        """
        with self.nets.torch.inference_mode():
            for _ in range(self.config.gradient_steps):
                self._sample(agents)
                self._gradient_steps(mask)

    def _sample(self, agents: np.ndarray) -> None:
        """Fill the minibatches of ``agents`` with experiences drawn uniformly from their memories.

        With ``combined_replay`` the last experience of each minibatch is the agent's newest.
        """
        memory, b = self.memory, self.config.batch_size
        rows = self._rows[: len(agents)]
        for k, i in enumerate(agents):
            start = i * memory.capacity  # numpy draws in [0, size) and adds start: integers(0, size)'s draws
            rows[k] = self._rngs[i].integers(start, start + memory.size[i], b)
        if self.config.combined_replay:
            rows[:, -1] = agents * memory.capacity + (memory.added[agents] - 1) % memory.capacity
        rows = rows.ravel()
        if len(agents) == len(self.agents):
            for source, batch in zip(memory.flat, self._minibatch.flat):
                source.take(rows, axis=0, out=batch, mode="clip")  # in range; "raise" would buffer
            return
        slots = (b * agents[:, None] + np.arange(b)).ravel()
        for source, batch in zip(memory.flat, self._minibatch.flat):
            batch[slots] = source[rows]

    def _gradient_steps(self, mask) -> None:
        nets, batch = self.nets, self._minibatch
        if not self.config.per_sample:
            nets.minibatch_step(batch, mask)
            return
        y, _ = nets.targets(batch.both_obs, batch.reward, batch.not_done)
        for j in range(self.config.batch_size):
            nets.gradient_step(batch.obs[:, j:j + 1], batch.action[:, j:j + 1], y[:, j:j + 1], mask)

    @contextmanager
    def _training(self):
        """Pin torch to one thread while training (tiny tensors: threads only add overhead)."""
        torch = self.nets.torch
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            yield
        finally:
            torch.set_num_threads(threads)

    # ------------------------------------------------------------- checkpoint
    def save(self, path: str | Path) -> None:
        """Write a ``torch.save`` checkpoint (atomically): weights, optimiser state, memories, counters,
        generators."""
        torch = self.nets.torch
        with atomic_file(path) as f:
            torch.save({"common": self._common_state(), "nets": self.nets.state_dict(),
                        "memory": self.memory.state_dict()}, f)

    @classmethod
    def load(cls, path: str | Path, env) -> DQNLearner:
        """Load a checkpoint written by :meth:`save` to continue training or to evaluate on ``env``."""
        import torch

        path = check_checkpoint_path(path)
        try:
            state = torch.load(path, weights_only=True)
            if not isinstance(state, dict) or not {"common", "nets", "memory"} <= state.keys():
                raise KeyError("common, nets, memory")
            learner = cls._from_common_state(state["common"], env, path)
            learner.nets.load_state_dict(state["nets"])
            learner.memory.load_state_dict(state["memory"])
        except CheckpointError as err:
            if str(path) in str(err):
                raise
            raise CheckpointError(f"{path}: {err}") from None
        except (*UNREADABLE, AttributeError) as err:
            raise CheckpointError(
                f"{path} is not a readable DQN checkpoint: it is damaged or truncated, or was not written "
                f"by DQNLearner.save ({type(err).__name__}); train again, or give another checkpoint"
            ) from None
        return learner
