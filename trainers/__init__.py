"""Trainers for the warehouse: independent tabular Q-learning, independent DQN, a shared SB3 policy.

Every trainer plays an environment only through the PettingZoo AEC API; the
independent learners also keep the env's generator state
(``env.unwrapped.np_random``) in their checkpoints, so that a resumed run goes
on exactly (``warehouse_rl.independent``).
"""
