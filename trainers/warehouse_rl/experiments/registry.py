"""The learners by name, as ``warehouse-rl train --algo NAME`` and the experiments know them.

Each entry is a learner class with the same interface: ``Config`` (a frozen
config dataclass), ``from_options(env, options, seed=...)``, ``learn``,
``predict``, ``evaluate``, ``save``, a classmethod ``load(path, env)`` and a
``checkpoint_suffix``. A class is imported when it is first looked up, so the
learners that need the optional extras (torch, stable-baselines3) cost nothing
to those that do not.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping


class _Learners(Mapping):
    """Name -> learner class, importing ``"module:Class"`` on first lookup."""

    def __init__(self, paths: dict[str, str]):
        self._paths = paths

    def __getitem__(self, name: str):
        module, cls = self._paths[name].split(":")
        return getattr(importlib.import_module(module), cls)

    def __iter__(self) -> Iterator[str]:
        return iter(self._paths)

    def __len__(self) -> int:
        return len(self._paths)


ALGORITHMS = _Learners({
    "q": "warehouse_rl.algorithms.tabular_q:QLearner",
    "dqn": "warehouse_rl.algorithms.dqn:DQNLearner",
    "ppo-shared": "warehouse_rl.shared.learners:SharedPPOLearner",
    "dqn-shared": "warehouse_rl.shared.learners:SharedDQNLearner",
})
"""Learner classes by ``--algo`` name."""



def learner_class(algorithm: str):
    """The learner class named ``algorithm``, or a clear error listing the names."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}: choose one of {', '.join(map(repr, ALGORITHMS))}")
    return ALGORITHMS[algorithm]
