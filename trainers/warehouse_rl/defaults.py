"""Defaults every layer reads: the learners, the experiment runner and the command line."""

from __future__ import annotations

from types import MappingProxyType

DEFAULT_EPISODES = MappingProxyType({"q": 1000, "dqn": 1000, "ppo-shared": 1500})
"""Training episodes when none are asked for, of the learners trained for a number of episodes.

The others (``dqn-shared``) are trained for a number of timesteps, so
``warehouse-rl train`` does not offer them. Known without importing a
learner, so the command line is built without the optional extras.
"""
