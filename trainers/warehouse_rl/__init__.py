"""Trainers for the warehouse: independent tabular Q-learning, independent DQN, a shared SB3 policy.

Every trainer plays an environment only through the PettingZoo AEC API, and
resumes through it too: the independent learners replay the env's resets from
their seed, so that a resumed run goes on exactly (``warehouse_rl.algorithms.independent``).
"""
