"""The shared-policy learners: the policy trained by SB3's PPO (``--algo ppo-shared``) or DQN (``dqn-shared``).

:class:`SharedPPOLearner` is ``warehouse-rl train --algo ppo-shared``
(sb3-contrib's ``MaskablePPO`` with ``mask_blocked``);
:class:`SharedDQNLearner` is from Python only: its exploration schedule needs
a ``timesteps`` budget. What they share is
:class:`~warehouse_rl.shared.base.SharedPolicyLearner`.
"""

from __future__ import annotations

from warehouse_rl.defaults import DEFAULT_EPISODES
from warehouse_rl.shared.base import SharedPolicyLearner
from warehouse_rl.shared.config import SharedDQNConfig, SharedPPOConfig
from warehouse_rl.shared.rollout import TorchRolloutBuffer, maskable_rollout_buffer

__all__ = ["SharedDQNLearner", "SharedPPOLearner"]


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
            buffer = maskable_rollout_buffer()
        else:
            from stable_baselines3 import PPO

            buffer = TorchRolloutBuffer
        return PPO(
            "MlpPolicy", self.venv, learning_rate=self.schedule, n_steps=c.n_steps, batch_size=c.batch_size,
            n_epochs=c.n_epochs, gamma=c.gamma, gae_lambda=c.gae_lambda, clip_range=c.clip_range,
            ent_coef=c.ent_coef, policy_kwargs=policy_kwargs, rollout_buffer_class=buffer, seed=self.seed,
            device="cpu", verbose=0,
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
