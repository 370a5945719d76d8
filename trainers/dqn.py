"""Independent DQN (the report's Algorithm 2): per agent a policy and a target network and a replay memory.

Every agent has its own networks ``in -> hidden -> ReLU -> hidden -> ReLU ->
n_actions`` (the report: hidden = 24), its own replay memory and its own
optimiser state; nothing is shared. For speed, the agents' networks are held
stacked, ``(n_agents, ...)`` per layer, and evaluated and trained together with
batched matrix products (``torch.baddbmm``); the backward pass of the small
MLP and the Adam update are written out over the stacked tensors, so that one
gradient step of every agent is a few dozen tensor operations instead of a few
dozen per agent. ``tests/test_trainers_dqn.py`` checks this against a
per-agent reference built from ``torch.nn.Linear``, autograd and
``torch.optim.Adam``.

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

import pickle
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from trainers.independent import (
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
        if not isinstance(self.per_sample, bool):
            raise TypeError(f"per_sample must be True or False, got {self.per_sample!r}")
        check_choice("optimizer", self.optimizer, OPTIMIZERS)
        if self.learning_starts > self.memory:
            raise ValueError(
                f"learning_starts={self.learning_starts} exceeds memory={self.memory}: "
                "training would never start"
            )


class StackedQNetworks:
    """The policy and target networks of ``n`` agents, stacked, with their Adam or SGD state.

    Every buffer (weights, target weights, gradient, Adam's moments) is one
    float32 tensor ``(n, P)``: row ``i`` holds all ``P`` parameters of agent
    ``i``, so the optimiser is a handful of operations on whole buffers and
    restricting it to some agents is a broadcast ``(n, 1)`` mask.
    ``layers(buffer)`` gives the per-layer views ``W1 (n, in, h), b1 (n, 1, h),
    W2, b2, W3 (n, h, A), b3``.
    """

    def __init__(self, n: int, n_in: int, hidden: int, n_actions: int, config: DQNConfig, seed: int):
        import torch

        self.torch = torch
        self.n, self.n_in, self.n_actions = n, n_in, n_actions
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
        self.updates = np.zeros(n, dtype=np.int64)
        """Optimiser steps taken, per agent (Adam's bias correction)."""
        self.param_layers = self.layers(self.params)
        self._init(seed)
        self.target.copy_(self.params)
        self.np_layers = [layer.numpy() for layer in self.param_layers]

    def layers(self, buffer):
        """Per-layer views of a buffer ``(n, P)``: ``[W1, b1, W2, b2, W3, b3]``, each ``(n, rows, cols)``."""
        views, offset = [], 0
        for a, b in self.shapes:
            views.append(buffer[:, offset:offset + a * b].unflatten(1, (a, b)))
            offset += a * b
        return views

    def _init(self, seed: int) -> None:
        """``torch.nn.Linear``'s default: weights and biases uniform in +-1/sqrt(fan_in), per agent."""
        gen = self.torch.Generator().manual_seed(seed)
        views = self.param_layers
        for k in range(0, len(views), 2):
            bound = 1.0 / self.shapes[k][0] ** 0.5
            for agent in range(self.n):
                for view in (views[k], views[k + 1]):
                    view[agent].uniform_(-bound, bound, generator=gen)

    def q_values(self, i: int, x: np.ndarray) -> np.ndarray:
        """Agent ``i``'s policy-network Q-values for one flat float32 observation (numpy, no torch call)."""
        w1, b1, w2, b2, w3, b3 = self.np_layers
        h = np.maximum(x @ w1[i] + b1[i, 0], 0.0)
        h = np.maximum(h @ w2[i] + b2[i, 0], 0.0)
        return h @ w3[i] + b3[i, 0]

    def forward(self, layers, x):
        """Q-values ``(n, B, A)`` of a batch ``x`` ``(n, B, in)``, and the hidden activations."""
        w1, b1, w2, b2, w3, b3 = layers
        torch = self.torch
        h1 = torch.baddbmm(b1, x, w1).relu_()
        h2 = torch.baddbmm(b2, h1, w2).relu_()
        return torch.baddbmm(b3, h2, w3), h1, h2

    def targets(self, both_obs, reward, not_done):
        """Targets ``y = r + gamma * (1 - done) * max_a' Q_target(s', a')`` ``(n, B)``, and the policy's pass.

        ``both_obs (2n, B, in)``: the observations ``s`` of the ``n`` agents'
        minibatches, then their next observations ``s'``; one batched pass
        evaluates the policy networks on ``s`` and the target networks on ``s'``.
        """
        q, h1, h2 = self.forward(self.both_layers, both_obs)
        n = self.n
        y = self.torch.addcmul(reward, not_done, q[n:].amax(2), value=self.config.gamma)
        return y, (q[:n], h1[:n], h2[:n])

    def gradient_step(self, obs, action, y, mask, policy_pass=None):
        """One optimiser step per agent in ``mask`` on the mean of ``(y - Q(s, a))^2`` over its batch.

        ``obs (n, B, in)``, ``action (n, B, 1)`` int64, ``y (n, B)``; ``mask``:
        a bool tensor ``(n,)`` of the agents that learn, or None for all;
        ``policy_pass``: the policy networks' pass on ``obs`` if already made.
        """
        torch = self.torch
        w1, _, w2, _, w3, _ = self.param_layers
        q, h1, h2 = self.forward(self.param_layers, obs) if policy_pass is None else policy_pass
        error = (q.gather(2, action).squeeze(2) - y).mul_(2.0 / obs.shape[1])
        d_q = torch.zeros_like(q).scatter_(2, action, error.unsqueeze(2))
        d_h2 = torch.bmm(d_q, w3.transpose(1, 2)).mul_(h2 > 0)
        d_h1 = torch.bmm(d_h2, w2.transpose(1, 2)).mul_(h1 > 0)
        grads = (torch.bmm(obs.transpose(1, 2), d_h1), d_h1.sum(1), torch.bmm(h1.transpose(1, 2), d_h2),
                 d_h2.sum(1), torch.bmm(h2.transpose(1, 2), d_q), d_q.sum(1))
        torch.cat([g.flatten(1) for g in grads], 1, out=self.grad)
        self._optimizer_step(mask)

    def _optimizer_step(self, mask) -> None:
        """Adam (torch's single-tensor formula) or SGD on the agents in ``mask`` (None: all)."""
        torch, lr, grad = self.torch, self.config.alpha, self.grad
        m, v, params = self.exp_avg, self.exp_avg_sq, self.params
        learning = np.ones(self.n, dtype=bool) if mask is None else mask.numpy()
        self.updates += learning
        if mask is None and self.updates.min() == self.updates.max():
            t = int(self.updates[0])
            if self.config.optimizer == "sgd":
                params.add_(grad, alpha=-lr)
                return
            beta1, beta2 = ADAM_BETAS
            m.lerp_(grad, 1 - beta1)
            v.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
            denom = (v.sqrt() / (1 - beta2 ** t) ** 0.5).add_(ADAM_EPS)
            params.addcdiv_(m, denom, value=-lr / (1 - beta1 ** t))
            return
        selected = torch.from_numpy(learning.astype(np.float32)).unsqueeze(1)
        if self.config.optimizer == "sgd":
            params.addcmul_(grad, selected, value=-lr)
            return
        beta1, beta2 = ADAM_BETAS
        t = np.maximum(self.updates, 1)
        bias2_sqrt = torch.from_numpy(((1 - beta2 ** t) ** 0.5).astype(np.float32)).unsqueeze(1)
        step_size = torch.from_numpy((lr / (1 - beta1 ** t)).astype(np.float32)).unsqueeze(1) * selected
        m.addcmul_(selected, grad - m, value=1 - beta1)
        v.addcmul_(selected, torch.addcmul(v.mul(-(1 - beta2)), grad, grad, value=1 - beta2))
        denom = (v.sqrt() / bias2_sqrt).add_(ADAM_EPS)
        params.addcmul_(m / denom, step_size, value=-1)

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
                raise ValueError(
                    f"checkpoint {name} has shape {tuple(state[name].shape)}, this env's networks need "
                    f"{tuple(buffer.shape)}: load it with the env (and config) it was trained with"
                )
            buffer.copy_(state[name])
        self.updates[:] = state["updates"].numpy()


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
            raise ValueError("the checkpoint's replay memory does not fit this config's memory or this env")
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
        torch = self.nets.torch
        b = config.batch_size
        self._batch = {
            "both_obs": np.zeros((2 * n, b, self.n_in), dtype=np.float32),
            "action": np.zeros((n, b, 1), dtype=np.int64),
            "reward": np.zeros((n, b), dtype=np.float32),
            "not_done": np.zeros((n, b), dtype=np.float32),
        }
        self._batch_t = {k: torch.from_numpy(v) for k, v in self._batch.items()}

    def _vector(self, observation) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32).reshape(self.n_in)

    def _greedy(self, i: int, observation, rng: np.random.Generator) -> int:
        return int(np.argmax(self.nets.q_values(i, self._vector(observation))))

    def _transition(self, i, obs, action, reward, next_obs, terminal) -> None:
        if self._pending[i]:
            self._flush()
        self.memory.add(i, self._vector(obs), action, reward, self._vector(next_obs), terminal)
        self._pending[i] = True

    def _flush(self) -> None:
        """The deferred gradient steps and target syncs of every agent with a new transition."""
        pending = self._pending
        if not pending.any():
            return
        memory, config, torch = self.memory, self.config, self.nets.torch
        learning = pending & (memory.size >= config.learning_starts)
        if learning.any():
            mask = None if learning.all() else torch.from_numpy(learning.copy())
            for _ in range(config.gradient_steps):
                self._sample(np.flatnonzero(learning))
                self._gradient_steps(mask)
        sync = pending & (memory.added % config.target_sync == 0)
        if sync.any():
            self.nets.sync(torch.from_numpy(sync))
        pending[:] = False

    def _sample(self, agents: np.ndarray) -> None:
        """Fill the minibatch buffers of ``agents`` with experiences drawn from their memories."""
        memory, b, batch = self.memory, self.config.batch_size, self._batch
        rows = np.stack([self._rngs[i].integers(0, memory.size[i], b) for i in agents])
        flat = (agents[:, None] * memory.capacity + rows).ravel()
        for name, rows_of in (("obs", agents), ("next_obs", agents + len(self.agents))):
            batch["both_obs"][rows_of] = getattr(memory, name).reshape(-1, self.n_in)[flat].reshape(len(agents), b, -1)
        batch["action"][agents, :, 0] = memory.action.reshape(-1)[flat].reshape(len(agents), b)
        for name in ("reward", "not_done"):
            batch[name][agents] = getattr(memory, name).reshape(-1)[flat].reshape(len(agents), b)

    def _gradient_steps(self, mask) -> None:
        nets, t = self.nets, self._batch_t
        obs = t["both_obs"][: len(self.agents)]
        y, policy_pass = nets.targets(t["both_obs"], t["reward"], t["not_done"])
        if not self.config.per_sample:
            nets.gradient_step(obs, t["action"], y, mask, policy_pass)
            return
        for j in range(self.config.batch_size):
            nets.gradient_step(obs[:, j:j + 1], t["action"][:, j:j + 1], y[:, j:j + 1], mask)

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
        """Write a ``torch.save`` checkpoint: weights, optimiser state, memories, counters, generators."""
        torch = self.nets.torch
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"common": self._common_state(), "nets": self.nets.state_dict(),
                    "memory": self.memory.state_dict()}, path)

    @classmethod
    def load(cls, path: str | Path, env) -> DQNLearner:
        """Load a checkpoint written by :meth:`save` to continue training or to evaluate on ``env``."""
        import torch

        path = check_checkpoint_path(path)
        try:
            state = torch.load(path, weights_only=True)
        except (RuntimeError, EOFError, OSError, ValueError, pickle.UnpicklingError, zipfile.BadZipFile) as err:
            raise ValueError(
                f"{path} is not a readable DQN checkpoint (truncated, or not written by DQNLearner.save): {err}"
            ) from err
        if not isinstance(state, dict) or not {"common", "nets", "memory"} <= state.keys():
            raise ValueError(f"{path} is a torch file but not a DQN checkpoint written by DQNLearner.save")
        common, nets, memory = state["common"], state["nets"], state["memory"]
        learner = cls._from_common_state(common, env, path)
        learner.nets.load_state_dict(nets)
        learner.memory.load_state_dict(memory)
        return learner
