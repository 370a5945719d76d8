"""The shared-policy learners' configs: what both share, then PPO's and DQN's own fields."""

from __future__ import annotations

from dataclasses import dataclass

from warehouse_env.batch.features import DISTANCES, Distances
from warehouse_rl.algorithms.independent import check_int, check_number

__all__ = ["DISTANCES", "Distances", "SharedConfig", "SharedDQNConfig", "SharedPPOConfig"]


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
    """Add the moves to the delivery point, computed by the batch core, to
    the policy's features (:func:`warehouse_env.batch.features.features`):
    ``"shelves"`` around the shelves, ``"shelves+robots"`` around the other
    robots too; what a planner would tell each robot. ``"none"``: the policy
    sees only the map around it and must learn to find paths itself."""
    mask_blocked: bool = False
    """Never choose a move that the observation shows is blocked (off the
    grid, into a shelf or into another robot; :func:`~warehouse_rl.shared.features.free_moves`),
    in training and in ``predict``: PPO becomes sb3-contrib's ``MaskablePPO``.
    PPO only (SB3's DQN has no masks)."""
    shaping: float = 0.5
    """Reward shaping during training: each move earns ``phi(s') - phi(s)`` on
    top of the env's reward, with ``phi`` minus ``shaping`` times the moves left
    to the delivery point around the shelves
    (:class:`~warehouse_rl.shared.features.DeliveryPotential`): ``+shaping`` for a move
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
