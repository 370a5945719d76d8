"""What every shared-policy learner does: one Stable-Baselines3 policy acts for every robot.

Training runs on the batch simulator (:func:`warehouse_env.vector_env`)
through :class:`~warehouse_rl.shared.vec_env.SharedPolicyVecEnv`, one SB3 slot
per robot per warehouse; the SB3 algorithm is the subclass's
(:mod:`warehouse_rl.shared.learners`). The policy's input is the batch
core's egocentric feature vector (:mod:`warehouse_env.batch.features`);
``predict`` computes the same vector from a robot's ``"channels"``
observation, so the policy acts in the AEC env as it was trained.

Budgets: ``learn(episodes)`` trains until that many more warehouse episodes
have ended (the unit of the other trainers; the step size then decays
linearly to 0 over those episodes), ``learn(timesteps=N)`` for ``N`` more slot
steps. Evaluation plays the AEC env with greedy actions through
:func:`warehouse_rl.acting.evaluate_policy` (or the parallel env, one batched
``predict`` per cycle), so its rows and ``episodes.csv`` have the other
trainers' columns. Each call runs with the learner's own torch
thread count and generators and gives the caller's back
(:mod:`warehouse_rl.shared.process`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.utils import configure_logger

import warehouse_env
from warehouse_env.config import WarehouseConfig
from warehouse_rl import determinism
from warehouse_rl.acting import evaluate_policy, read_batch
from warehouse_rl.algorithms.independent import (
    UNREADABLE,
    CheckpointError,
    IndependentLearner,
    check_checkpoint_path,
    check_int,
)
from warehouse_rl.common import EpisodeLog
from warehouse_rl.shared.checkpoint import read_checkpoint, unreadable, write_checkpoint
from warehouse_rl.shared.config import SharedConfig
from warehouse_rl.shared.features import DeliveryPotential, free_moves, policy_features
from warehouse_rl.shared.policy import EgocentricExtractor
from warehouse_rl.shared.process import ProcessState
from warehouse_rl.shared.training import Anneal, TrainingMonitor
from warehouse_rl.shared.vec_env import SharedPolicyVecEnv


class SharedPolicyLearner:
    """One SB3 policy for all robots: ``learn``, ``predict``, ``act``, ``evaluate``, ``save``, ``load``.

    Subclasses set ``Config``, ``algorithm`` and the SB3 model (``_make_model``).

    Arguments:
        env: a warehouse env (AEC or parallel) or a ``WarehouseConfig``; its
            config defines the training and evaluation envs, switched to the
            ``"channels"`` observation. With ``random_maps`` set, every
            training episode draws a new map.
        config: the learner's config (default: ``Config()``).
        seed: seeds SB3 (torch, action sampling) and the env copies (copy k
            with ``seed + k``).
    """

    Config = SharedConfig
    algorithm = "shared"
    checkpoint_suffix = ".zip"

    def __init__(self, env, config: SharedConfig | None = None, *, seed: int = 0):
        config = self.Config() if config is None else config
        if not isinstance(config, self.Config):
            raise TypeError(f"config must be a {self.Config.__name__}, got {type(config).__name__}")
        check_int("seed", seed, minimum=0)
        determinism.require()
        self.env_config = _channels_config(env)
        self.config = config
        self.seed = int(seed)
        self.episodes_done = 0
        self.agents = self.env_config.agents
        self.process = ProcessState(threads=1)
        """The thread count and generators this learner runs with; the caller's are restored after each call."""
        with self.process():
            train_config = dataclasses.replace(
                self.env_config, max_cycles=min(self.env_config.max_cycles, config.train_max_cycles)
            )
            potential = DeliveryPotential(config.shaping) if config.shaping > 0 else None
            self.venv = SharedPolicyVecEnv(train_config, config.n_envs, seed=self.seed, distances=config.distances,
                                           potential=potential, gamma=1.0, masks=config.mask_blocked)
            self.schedule = Anneal(config.alpha, config.anneal)
            self.model = self._make_model(self._policy_kwargs())
            self.model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-* folder in the temporary directory
        self._eval_env = self._eval_parallel_env = None

    from_options = classmethod(IndependentLearner.from_options.__func__)
    """Build a learner from a flat mapping of config fields (as the independent learners do)."""

    def _policy_kwargs(self) -> dict:
        return {
            "features_extractor_class": EgocentricExtractor,
            "features_extractor_kwargs": {"features_dim": self.config.features_dim},
            "net_arch": [self.config.hidden, self.config.hidden],
        }

    def _make_model(self, policy_kwargs: dict):
        raise NotImplementedError

    @property
    def timesteps_done(self) -> int:
        """Slot steps (robot moves and idle steps) trained so far."""
        return int(self.model.num_timesteps)

    def learn(
        self,
        episodes: int | None = None,
        log: str | Path | None = None,
        progress: bool = True,
        tensorboard: str | Path | None = None,
        *,
        timesteps: int | None = None,
        callback=None,
    ):
        """Train for ``episodes`` more env-copy episodes, or ``timesteps`` more slot steps; returns ``self``.

        Each finished episode adds one row per robot to ``log`` (an
        ``episodes.csv``, appended to when this learner has trained before).
        ``progress``: a tqdm bar. ``tensorboard``: a directory for SB3's
        TensorBoard scalars (needs the ``tensorboard`` package).
        ``callback(learner) -> bool``: called after each finished episode, once
        its rows are logged; True stops training there. Training runs with the
        learner's own thread count and generators (:attr:`process`), the
        callback's code included; the caller's are back when ``learn`` returns.
        """
        if (episodes is None) == (timesteps is None):
            raise ValueError("give exactly one budget: episodes=N or timesteps=N")
        name, budget = ("episodes", episodes) if timesteps is None else ("timesteps", timesteps)
        check_int(name, budget, minimum=0)
        if budget == 0:
            return self
        if episodes is not None and not self.episode_budget:
            raise ValueError(f"{self.algorithm}'s exploration schedule needs a timesteps=N budget, not episodes=N")
        from tqdm.auto import tqdm

        self.model.tensorboard_log = None if tensorboard is None else str(tensorboard)
        self.model.set_logger(Logger(folder=None, output_formats=[]) if tensorboard is None else
                              configure_logger(0, str(tensorboard), self.algorithm, reset_num_timesteps=False))
        self.schedule.remaining = None if episodes is None else 1.0
        bar = tqdm(total=int(budget), desc=f"{self.algorithm} training", unit="ep" if episodes else "step",
                   disable=not progress)
        csv_log = EpisodeLog(log, append=self.episodes_done > 0) if log is not None else None
        try:
            monitor = TrainingMonitor(self, csv_log, bar, episodes, callback)
            total = int(timesteps) if episodes is None else np.iinfo(np.int64).max // 4
            with self.process():
                self.model.learn(total, callback=monitor, reset_num_timesteps=False, tb_log_name=self.algorithm)
        finally:
            bar.close()
            if csv_log is not None:
                csv_log.close()
        return self

    episode_budget = True
    """Whether ``learn`` takes an ``episodes=N`` budget (what ``warehouse-rl train --episodes`` gives)."""
    _samples_actions = True

    def predict(self, observations, *, deterministic: bool = True):
        """The shared policy's actions for several robots' ``"channels"`` observations at once: ``(actions, None)``.

        ``observations``: a dict ``{agent: observation}`` (actions: a dict
        with the same keys) or an array ``(robots, 4, rows, cols)`` (actions:
        int64 ``(robots,)``); see :mod:`warehouse_rl.acting`. The policy acts
        for any robot, so a dict may name robots of another env (a map with
        more robots) and the array may have any number of rows. One forward
        pass of the policy on the batch's :func:`~warehouse_rl.shared.features.policy_features`.
        ``deterministic``: the greedy actions (True) or, for PPO, actions drawn
        from the policy's distribution (False; PPO's own way of acting, drawn
        with torch's generator, which :meth:`seed_sampling` seeds). SB3's DQN
        has no distribution to draw from: ``dqn-shared`` accepts only True.
        With ``mask_blocked`` each action is drawn among its robot's
        :func:`~warehouse_rl.shared.features.free_moves` (and the wait) (``self.model.predict``
        called directly, without ``action_masks=``, is not masked).
        """
        shape = (4, self.env_config.rows, self.env_config.cols)
        batch = read_batch(observations, self.agents, [shape], any_agent=True)
        if not deterministic and not self._samples_actions:
            raise ValueError(f"{self.algorithm} has no action distribution to sample: use deterministic=True")
        if not batch.index.size:
            return batch.actions(np.empty(0, dtype=np.int64)), None
        channels = np.asarray(batch.observations)
        masks = {"action_masks": free_moves(channels, self.env_config.wait_action)} if self.config.mask_blocked else {}
        with self.process("torch"):
            actions, _ = self.model.predict(policy_features(channels, self.config.distances),
                                            deterministic=deterministic, **masks)
        return batch.actions(np.asarray(actions, dtype=np.int64)), None

    def act(self, agent: str, observation, *, deterministic: bool = True) -> int:
        """One robot's action for its ``"channels"`` observation: :meth:`predict` on a batch of one."""
        return self.predict({agent: observation}, deterministic=deterministic)[0][agent]

    def seed_sampling(self, seed: int) -> None:
        """Seed the draws of ``predict(..., deterministic=False)`` (the learner's torch generator)."""
        check_int("seed", seed, minimum=0)
        with self.process("torch"):
            torch.manual_seed(seed)

    def evaluate(self, episodes: int = 1, seed: int | None = None, *, parallel: bool = False) -> list[dict]:
        """Greedy episodes, no learning; rows with ``warehouse_rl.common.COLUMNS``.

        ``seed`` seeds the env's first evaluation episode (None: its stream
        goes on; only random maps make episodes differ). The AEC env is played
        turn by turn (:meth:`act`); ``parallel=True`` plays the parallel env,
        one :meth:`predict` per cycle on the cycle's first observations, which
        can give other episodes (:func:`warehouse_rl.acting.evaluate_policy`).
        """
        check_int("episodes", episodes, minimum=0)
        if seed is not None:
            check_int("seed", seed, minimum=0)
        if parallel and self._eval_parallel_env is None:
            self._eval_parallel_env = warehouse_env.parallel_env(self.env_config)
        if not parallel and self._eval_env is None:
            self._eval_env = warehouse_env.env(self.env_config)
        with self.process("torch"):
            return evaluate_policy(self, self._eval_parallel_env if parallel else self._eval_env, episodes, seed)

    def save(self, path: str | Path) -> None:
        """Write the policy, optimiser state, config and warehouse config to one zip file (atomically)."""
        write_checkpoint(path, {
            "algorithm": self.algorithm,
            "seed": self.seed,
            "episodes_done": self.episodes_done,
            "timesteps_done": self.timesteps_done,
            "config": dataclasses.asdict(self.config),
            "warehouse": dataclasses.asdict(self.env_config),
        }, self.model)

    @classmethod
    def load(cls, path: str | Path, env=None):
        """Read a file written by :meth:`save`; ``env`` (optional) must have the same grid size."""
        path = check_checkpoint_path(path)
        meta, params = read_checkpoint(path, cls.algorithm, cls.__name__)
        try:
            saved = WarehouseConfig(**meta["warehouse"])
            if env is not None:
                target = _channels_config(env)
                if (target.rows, target.cols) != (saved.rows, saved.cols):
                    raise CheckpointError(
                        f"{path} was trained on a {saved.rows}x{saved.cols} grid but the env is "
                        f"{target.rows}x{target.cols}: load it with an env of the same size"
                    )
                saved = target
            config = {"shaping": 0.0, **meta["config"]}  # checkpoints from before shaping trained without it
            learner = cls(saved, cls.Config(**config), seed=int(meta["seed"]))
            learner.model.set_parameters(params, exact_match=True, device="cpu")
            learner.episodes_done = int(meta["episodes_done"])
            learner.model.num_timesteps = int(meta["timesteps_done"])
        except CheckpointError:
            raise
        except (*UNREADABLE, AttributeError) as err:
            raise unreadable(path, cls.__name__, err) from None
        return learner


def _channels_config(env) -> WarehouseConfig:
    config = env if isinstance(env, WarehouseConfig) else getattr(env, "config", None)
    if not isinstance(config, WarehouseConfig):
        raise TypeError(
            "env must be a warehouse env (warehouse_env.env(...) or parallel_env(...)) or a "
            f"WarehouseConfig, got {type(env).__name__}"
        )
    return dataclasses.replace(config, observation="channels", fixed_agents=False, flatten=False,
                               mask_in_observation=False, render_mode=None)
