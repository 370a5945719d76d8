"""What the independent learners share: the AEC loop, epsilon-greedy exploration, seeding, logging.

One learner object holds one model per agent (a Q-table, or a pair of
networks). It talks to the environment only through the PettingZoo AEC API:
``reset``, ``agent_iter``, ``last`` and ``step``. At an agent's turn
``last()`` gives the reward that agent accumulated since its previous action
and the observation it sees now; together with the agent's previous
observation and action that completes one transition ``(s, a, r, s', done)``.
When ``last()`` reports termination the transition is terminal (no
bootstrap); when it reports truncation it is not (the episode was cut, the
state was not terminal). The agent is then stepped with ``None``.

Seeding: the learner's seed spawns one ``numpy.random.Generator`` per agent
(exploration draws, replay sampling, random Q-table values), one for
evaluation, and the seed of the ``torch.Generator`` that initialises networks.
The env is reset with the learner's seed once, at the first training episode;
later episodes call ``reset()`` without a seed, so the env's own stream
continues (each reset of ``random_maps`` draws a map from it).

Resuming goes through the AEC API only: the learner never reads or writes the
env's generator. Training episode ``k`` is the env's ``k``-th reset since
``reset(seed=learner.seed)``, so the seed and ``episodes_done`` say where the
env's stream stands. When the env may have been reset by something else since
the last training episode (after :meth:`IndependentLearner.load`, after
:meth:`IndependentLearner.evaluate`, after an interrupted episode), the next
:meth:`IndependentLearner.learn` replays the resets first:
``reset(seed=seed)`` then ``reset()`` until ``episodes_done`` resets are done.
That puts the env's stream exactly where training left it when the env draws
random numbers only in ``reset()`` (ours does; an env that also draws while
stepping would resume on another stream). So training, saving, loading and
training on gives the same logs as training in one go. Resets the caller
makes on the env between two ``learn()`` calls, other than through the
learner, move the stream on as they would for any env.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Mapping
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from warehouse_env.validation import check_choice, check_int, check_number
from warehouse_rl.acting import (
    ObservationBatch,
    check_observation,
    evaluate_policy,
    parallel_twin,
    read_batch,
    unknown_agents,
)
from warehouse_rl.algorithms.checkpoints import (
    CHECKPOINT_FORMAT,
    UNREADABLE,
    CheckpointError,
    check_checkpoint_path,
)
from warehouse_rl.algorithms.env_checks import check_aec_env
from warehouse_rl.algorithms.learner_config import LearnerConfig
from warehouse_rl.common import EpisodeLog, EpisodeStats, tensorboard_writer
from warehouse_rl.progress import LatestLengths, StepBar

__all__ = ["CHECKPOINT_FORMAT", "UNREADABLE", "CheckpointError", "IndependentLearner", "LearnerConfig",
           "check_aec_env", "check_checkpoint_path", "check_choice", "check_int", "check_number"]


class IndependentLearner:
    """Base of the independent learners: one model per agent, trained in the AEC loop.

    Subclasses set ``Config``, ``algorithm`` (the registry name),
    ``checkpoint_suffix`` and ``_box_only`` (whether observations must be
    ``Box``), and implement the model hooks ``_greedy(i, obs, rng)`` (one
    agent's greedy action, in training), ``_greedy_batch(batch)`` (the greedy
    actions of an :class:`~warehouse_rl.acting.ObservationBatch`, for
    :meth:`predict`),
    ``_transition(i, obs, action, reward, next_obs, terminal)`` (learn from one
    completed transition, used by the AEC loop of :meth:`_episode`; a learner
    whose algorithm reads better as one loop overrides ``_episode`` instead, as
    DQN does), and the checkpoint format (``save`` and the classmethod ``load``).
    """

    Config = LearnerConfig
    algorithm = "independent"
    checkpoint_suffix = ""
    _box_only = True

    def __init__(self, env, config: LearnerConfig | None = None, *, seed: int = 0):
        config = self.Config() if config is None else config
        if not isinstance(config, self.Config):
            raise TypeError(f"config must be a {self.Config.__name__}, got {type(config).__name__}")
        check_int("seed", seed, minimum=0)
        check_aec_env(env, box_only=self._box_only)
        self.env = env
        self.config = config
        self.seed = int(seed)
        self.agents = list(env.possible_agents)
        self._index = {a: i for i, a in enumerate(self.agents)}
        self.n_actions = [int(env.action_space(a).n) for a in self.agents]
        self._action_start = [int(env.action_space(a).start) for a in self.agents]
        self._action_starts = np.array(self._action_start, dtype=np.int64)
        self._shapes = [getattr(env.observation_space(a), "shape", None) for a in self.agents]
        children = np.random.SeedSequence(self.seed).spawn(len(self.agents) + 2)
        self._rngs = [np.random.default_rng(c) for c in children[: len(self.agents)]]
        self._eval_seed = children[-2]
        self._torch_seed = int(children[-1].generate_state(1)[0])
        self.epsilon = np.full(len(self.agents), config.epsilon_start, dtype=np.float64)
        self.steps = np.zeros(len(self.agents), dtype=np.int64)
        """Actions taken in training, per agent."""
        self.episodes_done = 0
        self._exploring = 1.0
        """1.0 while the agents explore, 0.0 after ``config.greedy_after`` episodes (multiplies epsilon)."""
        self._env_in_sync = False
        """Whether the env's last reset was this learner's last training episode (no replay needed)."""
        self._eval_rng = np.random.default_rng(self._eval_seed)
        """Breaks ties where a model knows nothing of a state (an unseen Q-table key); reset per evaluate."""
        self._parallel_env = None
        """The parallel form of ``env``, made by the first ``evaluate(parallel=True)``."""

    @classmethod
    def from_options(cls, env, options: Mapping | None = None, *, seed: int = 0):
        """Build a learner from a flat mapping of config fields (a preset merged with overrides)."""
        options = dict(options or {})
        known = {f.name for f in dataclasses.fields(cls.Config)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(
                f"unknown {cls.algorithm} option(s) {unknown}; the options are: {', '.join(sorted(known))}"
            )
        return cls(env, cls.Config(**options), seed=seed)

    # ------------------------------------------------------------------ acting
    def predict(self, observations, *, deterministic: bool = True):
        """The greedy actions of several robots at once: ``(actions, None)``, no exploration, no learning.

        ``observations``: a dict ``{agent: observation}`` (actions: a dict with
        the same keys) or an array ``(n_robots, *obs_shape)`` (actions: int64
        ``(n_robots,)``); see :mod:`warehouse_rl.acting`. Each action is the
        one :meth:`act` gives that robot's observation alone.
        ``deterministic=False`` is refused: the greedy action is all these learners have.
        """
        if not deterministic:
            raise ValueError(f"{self.algorithm} has no action distribution to sample: use deterministic=True")
        batch = read_batch(observations, self.agents, self._shapes)
        return batch.actions(self._greedy_batch(batch) + self._action_starts[batch.index]), None

    def act(self, agent: str, observation, *, deterministic: bool = True) -> int:
        """``agent``'s greedy action for ``observation``: the one :meth:`predict` gives it in any batch.

        It takes the one-robot path of training's greedy moves (``_greedy``),
        the fastest for one robot; the tests check that both agree exactly.
        """
        if not deterministic:
            raise ValueError(f"{self.algorithm} has no action distribution to sample: use deterministic=True")
        i = self._index.get(agent)
        if i is None:
            raise unknown_agents([agent], self.agents)
        check_observation(agent, observation, self._shapes[i])
        return self._greedy(i, observation, self._eval_rng) + self._action_start[i]

    def _greedy_batch(self, batch: ObservationBatch) -> np.ndarray:
        raise NotImplementedError

    def _explore(self, i: int, observation) -> int:
        """Epsilon-greedy action of agent ``i`` (0-based); decays its epsilon afterwards."""
        rng = self._rngs[i]
        if rng.random() < self.epsilon[i] * self._exploring:
            action = int(rng.integers(self.n_actions[i]))
        else:
            action = self._greedy(i, observation, rng)
        config = self.config
        if config.epsilon_per == "step":
            self.epsilon[i] = max(config.epsilon_min, self.epsilon[i] * config.epsilon_decay)
        self.steps[i] += 1
        return action

    # ---------------------------------------------------------------- learning
    def learn(self, episodes: int, log: str | Path | None = None, progress: bool = True,
              tensorboard: str | Path | None = None, callback: Callable[[IndependentLearner], bool] | None = None):
        """Train for ``episodes`` more episodes; returns ``self``, so it can be called again to continue.

        ``log``: path of an ``episodes.csv`` (one row per episode and agent,
        columns ``warehouse_rl.common.COLUMNS``), appended to when this learner has
        trained before. ``progress``: a tqdm bar in robot-steps (the robots'
        actions), its total re-estimated after every episode as the steps done
        plus the episodes left times the mean length of the latest 10 episodes
        (:mod:`warehouse_rl.progress`), showing the episodes done, the mean
        return over the last 100 episodes and the mean epsilon. ``tensorboard``: a directory
        for TensorBoard scalars (needs the ``tensorboard`` package).
        ``callback(learner) -> bool``: called after each episode, once its rows
        are logged; a checkpoint saved there continues exactly; True stops
        training there.
        """
        check_int("episodes", episodes, minimum=0)
        writer = tensorboard_writer(tensorboard)
        recent: deque[float] = deque(maxlen=100 * len(self.agents))
        csv_log = EpisodeLog(log, append=self.episodes_done > 0) if log is not None else None
        bar = StepBar(episodes, desc=f"{self.algorithm} training", disable=not progress)
        lengths, steps, postfix = LatestLengths(), 0, ""
        try:
            if self.episodes_done and not self._env_in_sync:
                self._replay_resets()
            with self._training():
                for done in range(1, episodes + 1):
                    greedy_after = self.config.greedy_after
                    self._exploring = float(greedy_after == 0 or self.episodes_done < greedy_after)
                    self._env_in_sync = False  # until the episode is done (an interrupted one is replayed)
                    stats = self._episode(None if self.episodes_done else self.seed)
                    self._env_in_sync = True
                    if self.config.epsilon_per == "episode":
                        self.epsilon[:] = np.maximum(self.config.epsilon_min, self.epsilon * self.config.epsilon_decay)
                    rows = stats.rows(self.episodes_done)
                    self.episodes_done += 1
                    recent.extend(r["return"] for r in rows)
                    if csv_log is not None:
                        csv_log.write(rows)
                    if writer is not None:
                        for r in rows:
                            for key in ("return", "moves", "collisions", "delivered"):
                                writer.add_scalar(f"{r['agent']}/{key}", r[key], r["episode"])
                    if progress:
                        steps += lengths.add(sum(r["moves"] for r in rows))
                        if self.episodes_done % 10 == 0 or done == episodes:
                            postfix = f"mean_return={np.mean(recent):.2f}, epsilon={self.epsilon.mean():.3f}"
                        bar.show(steps, done, lengths.left(episodes - done), postfix)
                    if callback is not None and callback(self):
                        break
                    if not self._env_in_sync:  # the callback evaluated: replay before the next episode
                        self._replay_resets()
        finally:
            bar.close()
            if csv_log is not None:
                csv_log.close()
            if writer is not None:
                writer.close()
        return self

    def _replay_resets(self) -> None:
        """Put the env's stream where training left it: ``reset(seed=seed)``, then ``reset()``, ``episodes_done`` resets in all."""
        self.env.reset(seed=self.seed)
        for _ in range(self.episodes_done - 1):
            self.env.reset()
        self._env_in_sync = True

    def _episode(self, seed: int | None) -> EpisodeStats:
        """One training episode of the AEC loop (see the module docstring)."""
        env, index, starts = self.env, self._index, self._action_start
        env.reset(seed=seed)
        stats = EpisodeStats(self.agents)
        n = len(self.agents)
        last_obs: list = [None] * n
        last_action = [-1] * n
        last, step, observed, acted = env.last, env.step, stats.observed, stats.acted
        transition, explore = self._transition, self._explore
        for agent in env.agent_iter():
            obs, reward, termination, truncation, info = last()
            observed(agent, reward, termination, truncation, info)
            i = index[agent]
            if last_obs[i] is not None:
                transition(i, last_obs[i], last_action[i], float(reward), obs, bool(termination))
            if termination or truncation:
                last_obs[i] = None
                step(None)
                continue
            action = explore(i, obs)
            last_obs[i], last_action[i] = obs, action
            acted(agent)
            step(action + starts[i])
        return stats

    def _training(self):
        """A context for the training loop (the DQN learner pins torch to one thread)."""
        return nullcontext()

    # -------------------------------------------------------------- evaluation
    def evaluate(self, episodes: int = 1, seed: int | None = None, *, parallel: bool = False) -> list[dict]:
        """Greedy episodes, no learning, no exploration; rows with ``warehouse_rl.common.COLUMNS``.

        ``seed`` seeds the env's first evaluation episode (None: the env's
        stream goes on). The AEC env is played turn by turn, each robot acting
        on what it sees in its turn (:meth:`act`); ``parallel=True`` plays the
        warehouse's parallel env instead, one :meth:`predict` per cycle on the
        cycle's first observations, which can give other episodes
        (:func:`warehouse_rl.acting.evaluate_policy`). The next :meth:`learn`
        (from a ``learn`` callback: the next episode) replays the training
        resets first, so evaluating does not change what training does.
        """
        check_int("episodes", episodes, minimum=0)
        if seed is not None:
            check_int("seed", seed, minimum=0)
        if parallel and self._parallel_env is None:
            self._parallel_env = parallel_twin(self.env)
        env = self._parallel_env if parallel else self.env
        self._env_in_sync = False
        self._eval_rng = np.random.default_rng(self._eval_seed)
        return evaluate_policy(self, env, episodes, seed)
