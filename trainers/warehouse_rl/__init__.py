"""Trainers for the warehouse: independent tabular Q-learning, independent DQN, a shared SB3 policy.

The independent learners play an environment only through the PettingZoo AEC
API, and resume through it too: they replay the env's resets from their seed,
so that a resumed run goes on exactly (``warehouse_rl.algorithms.independent``).
The shared-policy learners train on the batch simulator (``warehouse_env.vector_env``)
and are scored through the AEC API (``warehouse_rl.shared``). How exactly a
seeded run repeats, and on which CPUs: ``warehouse_rl.determinism``.
"""

import os as _os

import warehouse_rl.determinism as _determinism

if _os.environ.get(_determinism.VARIABLE, "").strip() == "portable":
    _determinism.export_portable_settings()  # before anything computes with torch, which reads them then
