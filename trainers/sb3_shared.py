"""The shared-policy baseline: one Stable-Baselines3 policy acts for every robot.

Training runs on the PettingZoo parallel env with the ``"channels"``
observation, whose fourth plane is the robot's own delivery point, so one
policy can serve every robot. :class:`~warehouse_rl.vec_env.SharedPolicyVecEnv`
turns ``n_envs`` env copies into one SB3 ``VecEnv`` slot per robot per copy;
:class:`SharedPPOLearner` (``--algo ppo-shared``) trains it with PPO,
:class:`SharedDQNLearner` (``dqn-shared``, from Python only: it needs a ``timesteps`` budget) with DQN.

The policy's features are egocentric
(:class:`~warehouse_rl.vec_env.EgocentricExtractor`): the planes are re-centred on
the acting robot and joined with the offset to its delivery point, so what the
policy learns about "shelf to my right, goal up and to the left" carries over
to maps it never saw.
Two options help it most there (both off by default, both on in
``benchmarks/generalisation.py``): ``distances`` adds the moves to the
delivery point around the shelves (and the other robots) to the features,
and ``mask_blocked`` never lets it choose a blocked move (sb3-contrib's
``MaskablePPO``).

Budgets: ``learn(episodes)`` trains until that many more env-copy episodes
have ended (the unit of the other trainers; the step size then decays
linearly to 0 over those episodes), ``learn(timesteps=N)`` for ``N`` more slot
steps. Evaluation plays the AEC env with greedy actions through
:func:`warehouse_rl.common.play_episode`, so its rows and ``episodes.csv`` have
the other trainers' columns. SB3 and torch are imported only when a learner
is built (the ``sb3`` extra).
"""

from __future__ import annotations

import dataclasses
import io
import json
import typing
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

import warehouse_env
from warehouse_env.config import WarehouseConfig
from warehouse_rl.common import EpisodeLog, play_episode
from warehouse_rl.files import atomic_file
from warehouse_rl.independent import (
    UNREADABLE,
    CheckpointError,
    IndependentLearner,
    check_checkpoint_path,
    check_int,
    check_number,
)

Distances = Literal["none", "shelves", "shelves+robots"]
DISTANCES = typing.get_args(Distances)
"""What the policy's distance features go around (``SharedConfig.distances``):
nothing (no distance features), the shelves, or the shelves and the other robots."""
CHECKPOINT_FORMAT = "warehouse-rl-shared-policy"
"""The ``format`` entry of a shared-policy checkpoint's ``meta.json``."""


@dataclass(frozen=True, kw_only=True)
class SharedConfig:
    """What both shared-policy learners share."""

    n_envs: int = 8
    """Env copies stepped together; SB3 sees ``n_envs * n_robots`` envs."""
    train_max_cycles: int = 100
    """Training episodes are truncated after at most this many cycles (the env's
    ``max_cycles`` if lower). Truncation is bootstrapped, so a short cap only
    restarts wandering robots sooner; evaluation keeps the env's limit."""
    alpha: float = 0.001
    """Learning rate (Adam) at the start of each ``learn`` call."""
    anneal: bool = True
    """Decay the learning rate linearly to 0 over each ``learn`` call's budget."""
    gamma: float = 0.97
    """Discount factor."""
    features_dim: int = 128
    """Width of the egocentric features layer."""
    hidden: int = 64
    """Width of both hidden layers of the policy and value heads (PPO) or of the Q head (DQN)."""
    batch_size: int = 256
    """Minibatch size."""
    distances: Distances = "none"
    """Add the moves to the delivery point, computed from the observation, to
    the policy's features (:class:`~warehouse_rl.vec_env.EgocentricExtractor`):
    ``"shelves"`` around the shelves, ``"shelves+robots"`` around the other
    robots too; what a planner would tell each robot. ``"none"``: the policy
    sees only the map around it and must learn to find paths itself."""
    mask_blocked: bool = False
    """Never choose a move that the observation shows is blocked (off the
    grid, into a shelf or into another robot; :func:`~warehouse_rl.vec_env.free_moves`),
    in training and in ``predict``: PPO becomes sb3-contrib's ``MaskablePPO``.
    PPO only (SB3's DQN has no masks)."""
    shaping: float = 0.5
    """Reward shaping during training: each move earns ``phi(s') - phi(s)`` on
    top of the env's reward, with ``phi`` minus ``shaping`` times the moves left
    to the delivery point around the shelves
    (:class:`~warehouse_rl.vec_env.DeliveryPotential`): ``+shaping`` for a move
    closer, ``-shaping`` for one away, 0 for a blocked one. Episode logs keep the
    env's rewards. 0: off. See docs/shared_policy.md for why the difference is
    not discounted."""

    def __post_init__(self):
        for name in ("n_envs", "train_max_cycles", "features_dim", "hidden", "batch_size"):
            check_int(name, getattr(self, name), minimum=1)
        check_number("shaping", self.shaping, low=0.0, high=100.0)
        check_number("alpha", self.alpha, low=0.0, high=1.0)
        check_number("gamma", self.gamma, low=0.0, high=1.0)
        if self.alpha == 0.0:
            raise ValueError("alpha must be > 0 (a learning rate of 0 learns nothing), got 0")
        if self.distances not in DISTANCES:
            raise ValueError(f"distances must be one of {', '.join(DISTANCES)}, got {self.distances!r}")
        for name in ("anneal", "mask_blocked"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")


@dataclass(frozen=True, kw_only=True)
class SharedPPOConfig(SharedConfig):
    """The shared PPO learner (SB3's ``PPO``)."""

    n_steps: int = 128
    """Steps per slot in one rollout; a rollout holds ``n_steps * n_envs * n_robots`` samples."""
    n_epochs: int = 10
    """Passes over each rollout (fewer learnt too slowly in our probes)."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """Clipping of the probability ratio."""
    ent_coef: float = 0.01
    """Entropy bonus (less left robots stuck in our probes)."""

    def __post_init__(self):
        super().__post_init__()
        for name in ("n_steps", "n_epochs"):
            check_int(name, getattr(self, name), minimum=1)
        for name in ("gae_lambda", "clip_range", "ent_coef"):
            check_number(name, getattr(self, name), low=0.0, high=1.0)


@dataclass(frozen=True, kw_only=True)
class SharedDQNConfig(SharedConfig):
    """The shared DQN learner (SB3's ``DQN``)."""

    memory: int = 50_000
    """Replay memory capacity (one memory for all robots)."""
    learning_starts: int = 1_000
    """Slot steps before the first gradient step."""
    exploration_fraction: float = 0.3
    """Fraction of a ``timesteps`` budget over which epsilon falls from 1 to ``epsilon_min``."""
    epsilon_min: float = 0.02
    """Final exploration rate."""
    target_sync: int = 1_000
    """Slot steps between target-network syncs."""
    train_freq: int = 4
    """Steps of the whole VecEnv between gradient steps."""

    def __post_init__(self):
        super().__post_init__()
        for name in ("memory", "target_sync", "train_freq"):
            check_int(name, getattr(self, name), minimum=1)
        if self.mask_blocked:
            raise ValueError("mask_blocked=True needs ppo-shared (sb3-contrib's MaskablePPO); SB3's DQN has no action masks")
        check_int("learning_starts", self.learning_starts, minimum=0)
        for name in ("exploration_fraction", "epsilon_min"):
            check_number(name, getattr(self, name), low=0.0, high=1.0)


class _Anneal:
    """Learning-rate schedule: ``start`` times the budget's remaining fraction (or constant).

    SB3 measures the remaining fraction in timesteps; with an episode budget
    the training monitor sets :attr:`remaining` instead.
    """

    def __init__(self, start: float, anneal: bool):
        self.start, self.anneal = float(start), bool(anneal)
        self.remaining: float | None = None

    def __call__(self, progress_remaining: float) -> float:
        if not self.anneal:
            return self.start
        return self.start * (progress_remaining if self.remaining is None else self.remaining)


class _TrainingMonitor:
    """Called by SB3 after every VecEnv step: logs finished episodes, updates the bar, stops at the budget."""

    def __init__(self, learner: SharedPolicyLearner, log: EpisodeLog | None, bar, episodes: int | None,
                 callback=None):
        self.learner, self.log, self.bar, self.episodes, self.callback = learner, log, bar, episodes, callback
        self.stopped = False
        self.count = 0
        self.recent: list[float] = []

    def __call__(self, _locals: dict, _globals: dict) -> bool:
        learner, venv = self.learner, self.learner.venv
        finished, venv.finished = venv.finished, []
        if self.episodes is not None:
            finished = finished[: self.episodes - self.count]
        for records in finished:
            rows = [record.row(learner.episodes_done) for record in records]
            if self.log is not None:
                self.log.write(rows)
            learner.episodes_done += 1
            self.count += 1
            self.recent = (self.recent + [r["return"] for r in rows])[-100 * venv.n_robots:]
            if self.callback is not None and self.callback(learner):
                self.stopped = True
                break
        if self.episodes is not None:
            learner.schedule.remaining = max(0.0, 1.0 - self.count / self.episodes)
        if self.bar is not None:
            self.bar.update(venv.num_envs if self.episodes is None else len(finished))
            if finished and self.recent:
                self.bar.set_postfix(mean_return=f"{np.mean(self.recent):.2f}", refresh=False)
        return not self.stopped and (self.episodes is None or self.count < self.episodes)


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
        import torch

        from warehouse_rl.vec_env import DeliveryPotential, SharedPolicyVecEnv, free_moves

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
        self._free_moves = free_moves if config.mask_blocked else None
        self.venv = SharedPolicyVecEnv(lambda: warehouse_env.parallel_env(train_config), config.n_envs, seed=self.seed,
                                       potential=potential, gamma=1.0, action_mask=self._free_moves)
        self.schedule = _Anneal(config.alpha, config.anneal)
        self.model = self._make_model(self._policy_kwargs())
        self._eval_env = None

    from_options = classmethod(IndependentLearner.from_options.__func__)
    """Build a learner from a flat mapping of config fields (as the independent learners do)."""

    def _policy_kwargs(self) -> dict:
        from warehouse_rl.vec_env import EgocentricExtractor

        return {
            "features_extractor_class": EgocentricExtractor,
            "features_extractor_kwargs": {"features_dim": self.config.features_dim, "distances": self.config.distances},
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
        if tensorboard is None:
            from stable_baselines3.common.logger import Logger

            self.model.set_logger(Logger(folder=None, output_formats=[]))  # no /tmp/SB3-* folder per run
        self.schedule.remaining = None if episodes is None else 1.0
        bar = tqdm(total=int(budget), desc=f"{self.algorithm} training", unit="ep" if episodes else "step",
                   disable=not progress)
        csv_log = EpisodeLog(log, append=self.episodes_done > 0) if log is not None else None
        try:
            monitor = _TrainingMonitor(self, csv_log, bar, episodes, callback)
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
        ``mask_blocked`` the action is drawn among :func:`~warehouse_rl.vec_env.free_moves`
        (``self.model.predict`` called directly, without ``action_masks=``, is not masked).
        """
        shape = self.venv.observation_space.shape
        observation = np.asarray(observation)
        if observation.shape != shape:
            raise ValueError(
                f"{agent}: expected a 'channels' observation of shape {shape}, got {observation.shape}; "
                "make the env with observation='channels' on the same grid size"
            )
        if not deterministic and not self._samples_actions:
            raise ValueError(f"{self.algorithm} has no action distribution to sample: use deterministic=True")
        if self._free_moves is None:
            action, _ = self.model.predict(observation, deterministic=deterministic)
        else:
            action, _ = self.model.predict(observation, deterministic=deterministic,
                                           action_masks=self._free_moves(observation))
        return int(action)

    def seed_sampling(self, seed: int) -> None:
        """Seed the draws of ``predict(..., deterministic=False)`` (torch's global generator)."""
        import torch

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
    default_episodes = 1500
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
