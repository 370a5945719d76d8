"""The shared-policy baseline: one Stable-Baselines3 policy acts for every robot, trained on the batch simulator.

The modules, each importing only those before it:

* :mod:`~warehouse_rl.shared.config`: the learners' configs.
* :mod:`~warehouse_rl.shared.features`: what the policy sees and may do for
  one ``"channels"`` observation, and the shaping potential (the batch
  core's :mod:`warehouse_env.batch.features` on a board of one).
* :mod:`~warehouse_rl.shared.vec_env`: the SB3 ``VecEnv`` of ``warehouses x
  robots`` slots over :func:`warehouse_env.vector_env`.
* :mod:`~warehouse_rl.shared.policy`: the features extractor.
* :mod:`~warehouse_rl.shared.training`: the learning-rate schedule and the
  monitor that logs episodes and stops at the budget.
* :mod:`~warehouse_rl.shared.process`: the torch thread count and global
  generators a learner runs with, given back to the caller after each call.
* :mod:`~warehouse_rl.shared.checkpoint`: the checkpoint file.
* :mod:`~warehouse_rl.shared.rollout`: PPO's rollout buffers, minibatches
  gathered in torch.
* :mod:`~warehouse_rl.shared.base`: ``SharedPolicyLearner`` (``learn``,
  ``predict``, ``act``, ``evaluate``, ``save``, ``load``); ``evaluate_policy``
  comes from :mod:`warehouse_rl.acting`.
* :mod:`~warehouse_rl.shared.learners`: ``SharedPPOLearner`` (``--algo
  ppo-shared``) and ``SharedDQNLearner`` (``dqn-shared``).

Everything here needs the ``sb3`` extra (stable-baselines3, sb3-contrib, torch).
"""

from warehouse_rl.acting import evaluate_policy
from warehouse_rl.shared.base import SharedPolicyLearner
from warehouse_rl.shared.config import DISTANCES, SharedConfig, SharedDQNConfig, SharedPPOConfig
from warehouse_rl.shared.learners import SharedDQNLearner, SharedPPOLearner

__all__ = [
    "DISTANCES", "SharedConfig", "SharedDQNConfig", "SharedDQNLearner", "SharedPPOConfig", "SharedPPOLearner",
    "SharedPolicyLearner", "evaluate_policy",
]
