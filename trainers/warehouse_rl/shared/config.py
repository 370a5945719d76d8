"""The shared-policy learners' configs: what both share, then PPO's and DQN's own fields.

Every field is a :func:`warehouse_env.validation.setting`: its meaning and its
range live in the field's metadata, and :func:`~warehouse_env.validation.check_dataclass`
checks them all (``warehouse-rl train``'s options and help come from the same place).
"""

from __future__ import annotations

from dataclasses import dataclass

from warehouse_env.batch.features import DISTANCES, Distances
from warehouse_env.validation import check_dataclass, setting

__all__ = ["DISTANCES", "Distances", "SharedConfig", "SharedDQNConfig", "SharedPPOConfig"]


@dataclass(frozen=True, kw_only=True)
class SharedConfig:
    """What both shared-policy learners share."""

    n_envs: int = setting(8, "Env copies stepped together; SB3 sees ``n_envs * n_robots`` envs.", minimum=1)
    train_max_cycles: int = setting(100, """Training episodes are truncated after at most this many cycles
        (the env's ``max_cycles`` if lower). Truncation is bootstrapped, so a short cap only restarts
        wandering robots sooner; evaluation keeps the env's limit.""", minimum=1)
    alpha: float = setting(0.001, "Learning rate (Adam) at the start of each ``learn`` call.", low=0.0, high=1.0)
    anneal: bool = setting(True, "Decay the learning rate linearly to 0 over each ``learn`` call's budget.")
    gamma: float = setting(0.97, "Discount factor.", low=0.0, high=1.0)
    features_dim: int = setting(128, "Width of the egocentric features layer.", minimum=1)
    hidden: int = setting(64, "Width of both hidden layers of the policy and value heads (PPO) or of the Q "
                          "head (DQN).", minimum=1)
    batch_size: int = setting(256, "Minibatch size.", minimum=1)
    distances: Distances = setting("none", """Add the moves to the delivery point, computed by the batch
        core, to the policy's features (:func:`warehouse_env.batch.features.features`): ``"shelves"``
        around the shelves, ``"shelves+robots"`` around the other robots too; what a planner would tell
        each robot. ``"none"``: the policy sees only the map around it and must learn to find paths
        itself.""")
    mask_blocked: bool = setting(False, """Never choose a move that the observation shows is blocked (off
        the grid, into a shelf or into another robot; :func:`~warehouse_rl.shared.features.free_moves`),
        in training and in ``predict``: PPO becomes sb3-contrib's ``MaskablePPO``. PPO only (SB3's DQN
        has no masks).""")
    shaping: float = setting(0.5, """Reward shaping during training: each move earns ``phi(s') - phi(s)``
        on top of the env's reward, with ``phi`` minus ``shaping`` times the moves left to the delivery
        point around the shelves (:class:`~warehouse_rl.shared.features.DeliveryPotential`):
        ``+shaping`` for a move closer, ``-shaping`` for one away, 0 for a blocked one. Episode logs keep
        the env's rewards. 0: off. See docs/shared_policy.md for why the difference is not
        discounted.""", low=0.0, high=100.0)

    def __post_init__(self):
        check_dataclass(self)
        if self.alpha == 0.0:
            raise ValueError("alpha must be > 0 (a learning rate of 0 learns nothing), got 0")


@dataclass(frozen=True, kw_only=True)
class SharedPPOConfig(SharedConfig):
    """The shared PPO learner (SB3's ``PPO``)."""

    n_steps: int = setting(128, "Steps per slot in one rollout; a rollout holds ``n_steps * n_envs * "
                           "n_robots`` samples.", minimum=1)
    n_epochs: int = setting(10, "Passes over each rollout (fewer learnt too slowly in our probes).", minimum=1)
    gae_lambda: float = setting(0.95, "GAE lambda.", low=0.0, high=1.0)
    clip_range: float = setting(0.2, "Clipping of the probability ratio.", low=0.0, high=1.0)
    ent_coef: float = setting(0.01, "Entropy bonus (less left robots stuck in our probes).", low=0.0, high=1.0)


@dataclass(frozen=True, kw_only=True)
class SharedDQNConfig(SharedConfig):
    """The shared DQN learner (SB3's ``DQN``)."""

    memory: int = setting(50_000, "Replay memory capacity (one memory for all robots).", minimum=1)
    learning_starts: int = setting(1_000, "Slot steps before the first gradient step.", minimum=0)
    exploration_fraction: float = setting(0.3, "Fraction of a ``timesteps`` budget over which epsilon falls "
                                          "from 1 to ``epsilon_min``.", low=0.0, high=1.0)
    epsilon_min: float = setting(0.02, "Final exploration rate.", low=0.0, high=1.0)
    target_sync: int = setting(1_000, "Slot steps between target-network syncs.", minimum=1)
    train_freq: int = setting(4, "Steps of the whole VecEnv between gradient steps.", minimum=1)

    def __post_init__(self):
        super().__post_init__()
        if self.mask_blocked:
            raise ValueError("mask_blocked=True needs ppo-shared (sb3-contrib's MaskablePPO); SB3's DQN has no "
                             "action masks")
