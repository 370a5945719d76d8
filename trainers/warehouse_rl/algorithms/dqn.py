"""Independent DQN (the report's Algorithm 2): per agent a policy and a target network and a replay memory.

Every agent has its own networks ``in -> hidden -> ReLU -> hidden -> ReLU ->
n_actions`` (the report: hidden = 24), its own replay memory and its own
optimiser state; nothing is shared. :meth:`DQNLearner._episode` is the
algorithm, one function that reads top to bottom: act epsilon-greedy, store the
transition, sample a minibatch, targets from the target network, one gradient
step, and every ``target_sync`` (C) steps the target network copies the
policy network. The networks sit behind a small interface
(:mod:`warehouse_rl.algorithms.q_networks`) with two backends: ``"stacked"`` (the
default, :mod:`warehouse_rl.algorithms.stacked_q`: every agent's networks in a few
tensors, trained together, 5-10 times Stable-Baselines3's speed in
``benchmarks/dqn_speed.py``) and ``"torch"`` (:mod:`warehouse_rl.algorithms.torch_q`:
``torch.nn.Linear``, autograd and ``torch.optim``, one agent at a time).

Update schedule (one gradient step per move, as the report's Algorithm 2):
at an agent's turn, ``last()`` completes its previous transition, which is
stored in its memory; the agent picks its next action; then it takes
``gradient_steps`` gradient steps on minibatches of ``batch_size``
experiences sampled uniformly (with replacement) from its memory, once the
memory holds ``learning_starts`` experiences. Every ``target_sync`` stored
transitions of an agent, its target network is set to its policy network.

Loss: the mean over the minibatch of ``(y - Q(s, a))^2``, with
``y = r`` for terminal ``s'`` and ``y = r + gamma * max_a' Q_target(s', a')``
otherwise (a truncated episode bootstraps). ``per_sample=True`` is the
report's literal reading: one gradient step per experience of the minibatch,
in order, all with targets from the same target network.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import Literal

import numpy as np

from warehouse_env.validation import setting
from warehouse_rl import determinism
from warehouse_rl.algorithms.checkpoints import (
    UNREADABLE,
    CheckpointError,
    check_checkpoint_path,
    common_state,
    from_common_state,
)
from warehouse_rl.algorithms.independent import IndependentLearner, LearnerConfig
from warehouse_rl.algorithms.q_networks import ADAM_BETAS, ADAM_EPS, make_networks
from warehouse_rl.algorithms.replay import Minibatch, ReplayMemory
from warehouse_rl.common import EpisodeStats
from warehouse_rl.files import atomic_file

__all__ = ["ADAM_BETAS", "ADAM_EPS", "DQNConfig", "DQNLearner"]


@dataclass(frozen=True, kw_only=True)
class DQNConfig(LearnerConfig):
    """Independent DQN: Table II's parameters (inherited, ``alpha`` the optimiser's learning rate) and the rest."""

    hidden: int = setting(24, "Width of both hidden layers (the report: 24).", minimum=1)
    batch_size: int = setting(32, "B, experiences sampled per gradient step (Table II).", minimum=1)
    target_sync: int = setting(50, "C, an agent's target network copies its policy network every C of its "
                               "steps (Table II).", minimum=1)
    memory: int = setting(10_000, "Replay memory capacity per agent (our choice; the report gives none); the "
                          "oldest go first.", minimum=1)
    learning_starts: int = setting(32, "An agent starts its gradient steps once its memory holds this many "
                                   "experiences (our choice).", minimum=1)
    gradient_steps: int = setting(1, "Gradient steps per move of an agent (the report: 1).", minimum=1)
    combined_replay: bool = setting(False, """True: every minibatch holds the agent's newest experience in
        place of its last uniform draw (combined experience replay, Zhang and Sutton 2017), so a robot stuck
        in one state learns from it at every step. False: the report's uniform draws only.""")
    per_sample: bool = setting(False, """False: one gradient step on the minibatch's mean loss (standard
        DQN). True: the report's literal reading, one gradient step per experience (B steps).""")
    optimizer: Literal["adam", "sgd"] = setting("adam", """``"adam"`` (torch's defaults, betas 0.9/0.999,
        eps 1e-8) or plain ``"sgd"``. The report says "gradient descent step"; its learning rate 0.001 is
        Adam's default.""")
    backend: Literal["stacked", "torch"] = setting("stacked", """How the networks are computed
        (:mod:`warehouse_rl.algorithms.q_networks`): ``"stacked"``, every agent's networks in a few tensors trained
        together (fast); ``"torch"``, per agent ``torch.nn.Linear``, autograd and ``torch.optim`` (the
        plain reference, several times slower).""")

    def __post_init__(self):
        super().__post_init__()
        if self.learning_starts > self.memory:
            raise ValueError(
                f"learning_starts={self.learning_starts} exceeds memory={self.memory}: "
                "training would never start"
            )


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
        determinism.require()
        self.nets = make_networks(config.backend, n, self.n_in, config.hidden, self.n_actions[0], config,
                                  self._torch_seed)
        self.memory = ReplayMemory(n, config.memory, self.n_in)
        self._minibatch = Minibatch(n, config.batch_size, self.n_in)
        self._everyone = np.arange(n)
        self._gradient_slices = ([slice(j, j + 1) for j in range(config.batch_size)] if config.per_sample
                                 else [slice(None)])
        """The parts of a minibatch that each take one gradient step: all of it, or (per_sample) each experience."""

    def _vector(self, observation) -> np.ndarray:
        return np.asarray(observation, dtype=np.float32).reshape(self.n_in)

    def _greedy(self, i: int, observation, rng: np.random.Generator) -> int:
        return int(self.nets.q_values(i, self._vector(observation)).argmax())

    def _greedy_batch(self, batch) -> np.ndarray:
        """One batched pass of the robots' policy networks (``q_values_batch``), argmax per robot."""
        x = np.asarray(batch.observations, dtype=np.float32).reshape(len(batch.index), self.n_in)
        return self.nets.q_values_batch(batch.index, x).argmax(axis=1)

    def _episode(self, seed: int | None) -> EpisodeStats:
        """One episode of the report's Algorithm 2; every agent i has its own Q_i, Q'_i and D_i.

        Agent i's learning from a stored transition must only be done before its
        next action (nothing else touches its networks, memory or generator), so
        the learning of every agent with a new transition is done together: just
        before the first of them acts again, and at the end of the episode (the
        ``None`` turn). The results are those of one agent at a time.
        """
        env, nets, memory, config, rngs = self.env, self.nets, self.memory, self.config, self._rngs
        stats, new = EpisodeStats(self.agents), np.zeros(len(self.agents), dtype=bool)
        last_obs, last_action = [None] * len(self.agents), [-1] * len(self.agents)
        env.reset(seed=seed)
        for agent in chain(env.agent_iter(), [None]):
            i = self._index.get(agent)
            if agent is None or new[i]:  # learn from the transitions stored since the agents' last actions
                learning = new & (memory.size >= config.learning_starts)
                if learners := np.count_nonzero(learning):
                    agents, mask = ((self._everyone, None) if learners == len(new)
                                    else (np.flatnonzero(learning), learning))
                    with nets.training():
                        for _ in range(config.gradient_steps):
                            # sample a random minibatch of B transitions (s_j, a_j, r_j, s_j+1) from D_i
                            batch = memory.sample(agents, rngs, self._minibatch, newest=config.combined_replay)
                            # y_j = r_j if s_j+1 is terminal, else r_j + gamma * max_a' Q'_i(s_j+1, a')
                            y = nets.targets(batch)
                            # a gradient descent step on (y_j - Q_i(s_j, a_j))^2: on its mean over the
                            # minibatch, or (per_sample, the report's literal reading) on each j in turn
                            for j in self._gradient_slices:
                                nets.gradient_step(batch.obs[:, j], batch.action[:, j], y[:, j], mask)
                if np.count_nonzero(sync := new & (memory.added % config.target_sync == 0)):
                    nets.sync(sync)  # every C steps of agent i: Q'_i = Q_i
                new.fill(False)
            if agent is None:
                return stats
            obs, reward, termination, truncation, info = env.last()  # observe r_t and s_t+1
            stats.observed(agent, reward, termination, truncation, info)
            if last_obs[i] is not None:  # store the transition (s_t, a_t, r_t, s_t+1) in D_i
                memory.add(i, self._vector(last_obs[i]), last_action[i], float(reward), self._vector(obs),
                           bool(termination))
                new[i] = True
            if termination or truncation:
                last_obs[i] = None
                env.step(None)
                continue
            action = self._explore(i, obs)  # with probability epsilon a random a_t, else argmax_a Q_i(s_t, a)
            last_obs[i], last_action[i] = obs, action
            stats.acted(agent)
            env.step(action + self._action_start[i])

    @contextmanager
    def _training(self):
        """Pin torch to one thread while training (tiny tensors: threads only add overhead)."""
        import torch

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
        import torch

        with atomic_file(path) as f:
            torch.save({"common": common_state(self), "nets": self.nets.state_dict(),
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
            learner = from_common_state(cls, state["common"], env, path)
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
