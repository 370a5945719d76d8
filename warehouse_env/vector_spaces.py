"""The spaces of :class:`~warehouse_env.vector.VectorWarehouse`: one robot's, and the batch's.

One robot's spaces are the parallel env's own for the config
(:func:`robot_spaces`), so the two cannot drift apart. The batched spaces
have shape ``(num_envs, robots, ...)``:

* observations: Gymnasium's ``gymnasium.vector.utils.batch_space`` applied
  twice, over the robots and then over the warehouses
  (:func:`batched_observation_space`). It batches the ``Box`` of every
  observation mode and the ``Dict`` of ``mask_in_observation`` alike, as
  Gymnasium's own vector envs batch theirs.
* actions: a ``MultiDiscrete`` of shape ``(num_envs, robots)`` built
  explicitly (:func:`batched_action_space`). ``batch_space`` turns
  ``Discrete(4)`` into a ``MultiDiscrete`` once, but a ``MultiDiscrete``
  into an integer ``Box`` the second time, which would lose that the
  actions are discrete.

A batched ``Box`` holds its bounds as full arrays: ``low`` and ``high`` are
each as big as the batch's observations.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector.utils import batch_space

from warehouse_env.config import WarehouseConfig
from warehouse_env.parallel import WarehouseParallelEnv


def robot_spaces(config: WarehouseConfig) -> tuple[spaces.Space, spaces.Discrete]:
    """One robot's ``(observation_space, action_space)``: those of ``parallel_env(config)``."""
    env = WarehouseParallelEnv(config)
    agent = env.possible_agents[0]
    return env.observation_space(agent), env.action_space(agent)


def batched_observation_space(robot_space: spaces.Space, num_envs: int, n_robots: int) -> spaces.Space:
    """``robot_space`` batched to ``(num_envs, n_robots, ...)`` (a ``Dict`` key by key)."""
    return batch_space(batch_space(robot_space, n_robots), num_envs)


def batched_action_space(robot_space: spaces.Discrete, num_envs: int, n_robots: int) -> spaces.MultiDiscrete:
    """``MultiDiscrete`` ``(num_envs, n_robots)``: one action of ``robot_space`` per robot of every warehouse."""
    shape = (num_envs, n_robots)
    return spaces.MultiDiscrete(np.full(shape, robot_space.n), start=np.full(shape, robot_space.start))
