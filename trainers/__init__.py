"""Trainers for the warehouse: independent tabular Q-learning, independent DQN, a shared SB3 policy.

Every trainer talks to an environment only through the PettingZoo AEC API.
"""
