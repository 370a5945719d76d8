"""The shared-policy learners: one Stable-Baselines3 policy acts for every robot.

Training runs on the batch simulator (:func:`warehouse_env.vector_env`)
through :class:`~warehouse_rl.shared.vec_env.SharedPolicyVecEnv`, one SB3 slot
per robot per warehouse; :class:`SharedPPOLearner` (``--algo ppo-shared``)
trains it with PPO, :class:`SharedDQNLearner` (``dqn-shared``, from Python
only: it needs a ``timesteps`` budget) with DQN. The policy's input is the
batch core's egocentric feature vector (:mod:`warehouse_env.batch.features`);
``predict`` computes the same vector from a robot's ``"channels"``
observation, so the policy acts in the AEC env as it was trained.

Budgets: ``learn(episodes)`` trains until that many more warehouse episodes
have ended (the unit of the other trainers; the step size then decays
linearly to 0 over those episodes), ``learn(timesteps=N)`` for ``N`` more slot
steps. Evaluation plays the AEC env with greedy actions through
:func:`warehouse_rl.common.play_episode`, so its rows and ``episodes.csv`` have
the other trainers' columns.
"""

from __future__ import annotations

import dataclasses
import io
import json
import zipfile
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.utils import configure_logger

import warehouse_env
from warehouse_env.config import WarehouseConfig
from warehouse_rl.algorithms.independent import (
    UNREADABLE,
    CheckpointError,
    IndependentLearner,
    check_checkpoint_path,
    check_int,
)
from warehouse_rl.common import EpisodeLog, play_episode
from warehouse_rl.experiments.registry import DEFAULT_EPISODES
from warehouse_rl.files import atomic_file
from warehouse_rl.shared.config import SharedConfig, SharedDQNConfig, SharedPPOConfig
from warehouse_rl.shared.features import DeliveryPotential, free_moves, policy_features
from warehouse_rl.shared.policy import EgocentricExtractor
from warehouse_rl.shared.training import Anneal, TrainingMonitor
from warehouse_rl.shared.vec_env import SharedPolicyVecEnv

CHECKPOINT_FORMAT = "warehouse-rl-shared-policy"
"""The ``format`` entry of a shared-policy checkpoint's ``meta.json``."""


class SharedPolicyLearner:
    """One SB3 policy for all robots, with the verbs ``learn``, ``predict``, ``evaluate``, ``save``, ``load``.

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
        self.env_config = _channels_config(env)
        self.config = config
        self.seed = int(seed)
        self.episodes_done = 0
        self.agents = self.env_config.agents
        torch.set_num_threads(1)
        train_config = dataclasses.replace(
            self.env_config, max_cycles=min(self.env_config.max_cycles, config.train_max_cycles)
        )
        potential = DeliveryPotential(config.shaping) if config.shaping > 0 else None
        self.venv = SharedPolicyVecEnv(train_config, config.n_envs, seed=self.seed, distances=config.distances,
                                       potential=potential, gamma=1.0, masks=config.mask_blocked)
        self.schedule = Anneal(config.alpha, config.anneal)
        self.model = self._make_model(self._policy_kwargs())
        self.model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-* folder in the temporary directory
        self._eval_env = None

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
        its rows are logged; True stops training there.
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
            self.model.learn(total, callback=monitor, reset_num_timesteps=False, tb_log_name=self.algorithm)
        finally:
            bar.close()
            if csv_log is not None:
                csv_log.close()
        return self

    episode_budget = True
    """Whether ``learn`` takes an ``episodes=N`` budget (what ``warehouse-rl train --episodes`` gives)."""
    _samples_actions = True

    def predict(self, agent: str, observation, deterministic: bool = True) -> int:
        """The shared policy's action for ``agent``'s ``"channels"`` observation.

        ``deterministic``: the greedy action (True) or, for PPO, one drawn from
        the policy's distribution (False; PPO's own way of acting, drawn with
        torch's generator, which :meth:`seed_sampling` seeds). SB3's DQN has no
        distribution to draw from: ``dqn-shared`` accepts only True. With
        ``mask_blocked`` the action is drawn among :func:`~warehouse_rl.shared.features.free_moves`
        (``self.model.predict`` called directly, without ``action_masks=``, is not masked). The
        policy sees :func:`~warehouse_rl.shared.features.policy_features` of the observation.
        """
        shape = (4, self.env_config.rows, self.env_config.cols)
        observation = np.asarray(observation)
        if observation.shape != shape:
            raise ValueError(
                f"{agent}: expected a 'channels' observation of shape {shape}, got {observation.shape}; "
                "make the env with observation='channels' on the same grid size"
            )
        if not deterministic and not self._samples_actions:
            raise ValueError(f"{self.algorithm} has no action distribution to sample: use deterministic=True")
        masks = free_moves(observation) if self.config.mask_blocked else None
        features = policy_features(observation, self.config.distances)
        if masks is None:
            action, _ = self.model.predict(features, deterministic=deterministic)
        else:
            action, _ = self.model.predict(features, deterministic=deterministic, action_masks=masks)
        return int(action)

    def seed_sampling(self, seed: int) -> None:
        """Seed the draws of ``predict(..., deterministic=False)`` (torch's global generator)."""
        check_int("seed", seed, minimum=0)
        torch.manual_seed(seed)

    def evaluate(self, episodes: int = 1, seed: int | None = None) -> list[dict]:
        """Greedy AEC episodes, no learning; rows with ``warehouse_rl.common.COLUMNS``.

        ``seed`` seeds the env's first evaluation episode (None: its stream
        goes on; only random maps make episodes differ).
        """
        check_int("episodes", episodes, minimum=0)
        if seed is not None:
            check_int("seed", seed, minimum=0)
        if self._eval_env is None:
            self._eval_env = warehouse_env.env(self.env_config)
        return evaluate_policy(self, self._eval_env, episodes, seed)

    def save(self, path: str | Path) -> None:
        """Write the policy, optimiser state, config and warehouse config to one zip file (atomically)."""
        buffer = io.BytesIO()
        self.model.save(buffer, exclude=["replay_buffer", "lr_schedule", "learning_rate"])
        meta = {
            "format": CHECKPOINT_FORMAT,
            "algorithm": self.algorithm,
            "seed": self.seed,
            "episodes_done": self.episodes_done,
            "timesteps_done": self.timesteps_done,
            "config": dataclasses.asdict(self.config),
            "warehouse": _jsonable(dataclasses.asdict(self.env_config)),
        }
        with atomic_file(path) as f, zipfile.ZipFile(f, "w") as archive:
            archive.writestr("meta.json", json.dumps(meta, indent=1))
            archive.writestr("sb3_model.zip", buffer.getvalue())

    @classmethod
    def load(cls, path: str | Path, env=None):
        """Read a file written by :meth:`save`; ``env`` (optional) must have the same grid size."""
        path = check_checkpoint_path(path)
        try:
            with zipfile.ZipFile(path) as archive:
                meta = json.loads(archive.read("meta.json"))
                model_bytes = archive.read("sb3_model.zip")
            if meta.get("format") != CHECKPOINT_FORMAT or meta.get("algorithm") != cls.algorithm:
                raise CheckpointError(
                    f"{path} is not a {cls.algorithm} checkpoint (found format={meta.get('format')!r}, "
                    f"algorithm={meta.get('algorithm')!r}); use the learner class that wrote it"
                )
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
            learner.model.set_parameters(_sb3_params(model_bytes), exact_match=True, device="cpu")
            learner.episodes_done = int(meta["episodes_done"])
            learner.model.num_timesteps = int(meta["timesteps_done"])
        except CheckpointError:
            raise
        except (*UNREADABLE, AttributeError) as err:
            raise CheckpointError(
                f"{path} is not a readable shared-policy checkpoint: it is damaged or truncated, or was not "
                f"written by {cls.__name__}.save ({type(err).__name__}); train again, or give another checkpoint"
            ) from None
        return learner


class SharedPPOLearner(SharedPolicyLearner):
    """The shared policy trained by SB3's PPO (``--algo ppo-shared``)."""

    Config = SharedPPOConfig
    algorithm = "ppo-shared"
    default_episodes = DEFAULT_EPISODES["ppo-shared"]
    """``warehouse-rl train``'s budget when ``--episodes`` is not given (see docs/shared_policy.md)."""

    def _make_model(self, policy_kwargs: dict):
        c = self.config
        if c.mask_blocked:
            try:
                from sb3_contrib import MaskablePPO as PPO
            except ModuleNotFoundError as err:
                raise ModuleNotFoundError(
                    "mask_blocked=True needs sb3-contrib (its MaskablePPO): pip install 'warehouse-env[sb3]'"
                ) from err
        else:
            from stable_baselines3 import PPO
        return PPO(
            "MlpPolicy", self.venv, learning_rate=self.schedule, n_steps=c.n_steps, batch_size=c.batch_size,
            n_epochs=c.n_epochs, gamma=c.gamma, gae_lambda=c.gae_lambda, clip_range=c.clip_range,
            ent_coef=c.ent_coef, policy_kwargs=policy_kwargs, seed=self.seed, device="cpu", verbose=0,
        )


class SharedDQNLearner(SharedPolicyLearner):
    """The shared policy trained by SB3's DQN (``dqn-shared``; needs a ``timesteps`` budget, so not offered by
    ``warehouse-rl train``)."""

    Config = SharedDQNConfig
    algorithm = "dqn-shared"
    episode_budget = False
    _samples_actions = False

    def _make_model(self, policy_kwargs: dict):
        from stable_baselines3 import DQN

        c = self.config
        return DQN(
            "MlpPolicy", self.venv, learning_rate=self.schedule, buffer_size=c.memory,
            learning_starts=c.learning_starts, batch_size=c.batch_size, gamma=c.gamma,
            train_freq=c.train_freq, target_update_interval=c.target_sync,
            exploration_fraction=c.exploration_fraction, exploration_final_eps=c.epsilon_min,
            policy_kwargs=policy_kwargs, seed=self.seed, device="cpu", verbose=0,
        )


def evaluate_policy(learner: SharedPolicyLearner, env, episodes: int, seed: int | None = None, *,
                    deterministic: bool = True) -> list[dict]:
    """AEC episodes of ``learner`` on ``env`` (a ``"channels"`` AEC env); one row per robot per episode.

    ``deterministic``: greedy actions (the default), or actions drawn from the
    policy (see :meth:`SharedPolicyLearner.predict`).
    """
    rows = []
    for episode in range(episodes):
        stats = play_episode(env, lambda agent, obs, info: learner.predict(agent, obs, deterministic),
                             seed=seed if episode == 0 else None)
        rows.extend(stats.rows(episode))
    return rows


def _channels_config(env) -> WarehouseConfig:
    config = env if isinstance(env, WarehouseConfig) else getattr(env, "config", None)
    if not isinstance(config, WarehouseConfig):
        raise TypeError(
            "env must be a warehouse env (warehouse_env.env(...) or parallel_env(...)) or a "
            f"WarehouseConfig, got {type(env).__name__}"
        )
    return dataclasses.replace(config, observation="channels", fixed_agents=False, flatten=False,
                               mask_in_observation=False, render_mode=None)


def _sb3_params(model_bytes: bytes) -> dict:
    """The parameter dict (policy and optimiser state) of an SB3 model file."""
    from stable_baselines3.common.save_util import load_from_zip_file

    _, params, _ = load_from_zip_file(io.BytesIO(model_bytes), device="cpu")
    return params


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    return value
