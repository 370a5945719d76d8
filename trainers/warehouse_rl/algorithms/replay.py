"""The replay memories D_i of independent DQN, and the minibatches drawn from them.

Every agent has its own ring buffer of experiences ``(s, a, r, s', not done)``
(the oldest go first); all of them live in preallocated numpy arrays
``(n_agents, capacity, ...)`` so that the minibatches of every agent are
drawn with one ``take`` per field.
"""

from __future__ import annotations

import numpy as np

from warehouse_rl.algorithms.checkpoints import CheckpointError

FIELDS = ("obs", "next_obs", "action", "reward", "not_done")
"""The arrays of an experience, in the order of :attr:`Minibatch.flat` and :attr:`ReplayMemory.flat`."""


class Minibatch:
    """The minibatches of one gradient step of all agents: numpy arrays, and torch tensors sharing their memory.

    ``both_obs (2n, B, in)``: the observations ``s`` of the ``n`` agents'
    experiences, then their next observations ``s'``; ``action (n, B, 1)``,
    ``reward (n, B)``, ``not_done (n, B)``. Replay sampling writes the numpy
    side (:attr:`flat`), the networks read the tensors.
    """

    def __init__(self, n: int, batch: int, n_in: int):
        import torch

        self.size = batch
        both_obs = np.zeros((2 * n, batch, n_in), dtype=np.float32)
        action = np.zeros((n, batch, 1), dtype=np.int64)
        reward = np.zeros((n, batch), dtype=np.float32)
        not_done = np.zeros((n, batch), dtype=np.float32)
        self.flat = (both_obs[:n].reshape(n * batch, n_in), both_obs[n:].reshape(n * batch, n_in),
                     action.reshape(n * batch), reward.reshape(n * batch), not_done.reshape(n * batch))
        """Views with one row per experience (agent ``i``'s ``j``-th is row ``i * B + j``), as :data:`FIELDS`."""
        self.both_obs, self.action, self.reward, self.not_done = (
            torch.from_numpy(a) for a in (both_obs, action, reward, not_done))
        self.obs = self.both_obs[:n]
        self.next_obs = self.both_obs[n:]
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
                          for name in FIELDS)
        """Views of the arrays of :data:`FIELDS` with one row per slot: agent ``i``'s slot ``k``
        is row ``i * capacity + k``."""
        self._rows = np.zeros((n, 0), dtype=np.int64)
        """The replay rows (of :attr:`flat`) of the next minibatches (sized at the first draw)."""

    def add(self, i: int, obs, action: int, reward: float, next_obs, terminal: bool) -> None:
        k = self.added[i] % self.capacity
        self.obs[i, k] = obs
        self.next_obs[i, k] = next_obs
        self.action[i, k] = action
        self.reward[i, k] = reward
        self.not_done[i, k] = 0.0 if terminal else 1.0
        self.added[i] += 1
        self.size[i] = min(self.size[i] + 1, self.capacity)

    def sample(self, agents: np.ndarray, rngs, out: Minibatch, *, newest: bool = False) -> Minibatch:
        """Fill ``out``'s minibatches of ``agents`` (indices) with experiences drawn uniformly, with
        replacement, each from the agent's memory with the agent's generator (``rngs[i]``).

        ``newest``: the last experience of each minibatch is the agent's newest (combined replay).
        """
        b, n = out.size, len(agents)
        if self._rows.shape[1] != b:
            self._rows = np.zeros((len(self.size), b), dtype=np.int64)
        rows = self._rows[:n]
        for k, i in enumerate(agents):
            start = i * self.capacity  # numpy draws in [0, size) and adds start: integers(0, size)'s draws
            rows[k] = rngs[i].integers(start, start + self.size[i], b)
        if newest:
            rows[:, -1] = agents * self.capacity + (self.added[agents] - 1) % self.capacity
        rows = rows.ravel()
        if n == len(self.size):
            for source, batch in zip(self.flat, out.flat):
                source.take(rows, axis=0, out=batch, mode="clip")  # in range; "raise" would buffer
            return out
        slots = (b * agents[:, None] + np.arange(b)).ravel()
        for source, batch in zip(self.flat, out.flat):
            batch[slots] = source[rows]
        return out

    def state_dict(self) -> dict:
        import torch

        used = int(self.size.max())
        return {name: torch.from_numpy(getattr(self, name)[:, :used].copy()) for name in FIELDS} | {
            "size": torch.from_numpy(self.size.copy()), "added": torch.from_numpy(self.added.copy())}

    def load_state_dict(self, state: dict) -> None:
        used = state["obs"].shape[1]
        if used > self.capacity or state["obs"].shape[2] != self.obs.shape[2]:
            raise CheckpointError("its replay memory does not fit this config's memory or this env")
        for name in FIELDS:
            getattr(self, name)[:, :used] = state[name].numpy()
        self.size[:] = state["size"].numpy()
        self.added[:] = state["added"].numpy()
