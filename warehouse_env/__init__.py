"""A multi-robot warehouse for reinforcement learning, as a PettingZoo AEC environment.

Robots move one at a time on a grid with shelves and deliver to their delivery
points (Dalbom and Eriksson, KTH, 2019). ``env()`` and ``raw_env()`` give the
AEC env, ``parallel_env()`` its parallel form; all take a ``WarehouseConfig``
and/or any of its fields as keywords.
"""

from __future__ import annotations

import pettingzoo

from warehouse_env import layouts
from warehouse_env.aec import WarehouseEnv
from warehouse_env.config import WarehouseConfig, paper_case
from warehouse_env.parallel import WarehouseParallelEnv
from warehouse_env.vector import vector_env

__version__ = "0.1.0"
__all__ = [
    "WarehouseConfig",
    "WarehouseEnv",
    "WarehouseParallelEnv",
    "__version__",
    "env",
    "layouts",
    "paper_case",
    "parallel_env",
    "raw_env",
    "vector_env",
]


def raw_env(config: WarehouseConfig | None = None, *, render_mode: str | None = None, **fields) -> WarehouseEnv:
    """The AEC env. Its checks (actions, order of calls) are built in."""
    return WarehouseEnv(config, render_mode=render_mode, **fields)


def env(config: WarehouseConfig | None = None, *, render_mode: str | None = None, **fields) -> WarehouseEnv:
    """The AEC env for users: the same object as :func:`raw_env`.

    PettingZoo's generic safety wrappers (order enforcing, bounds checks) cost
    3-5x on a fast env; the same checks are built into ``WarehouseEnv``
    instead: a bad action, a step before ``reset``, or a non-None action for a
    finished robot raise a clear error.
    """
    return WarehouseEnv(config, render_mode=render_mode, **fields)


def parallel_env(
    config: WarehouseConfig | None = None, *, render_mode: str | None = None, **fields
) -> WarehouseParallelEnv:
    """The parallel form: one ``step(actions)`` moves every live robot once, in turn order."""
    return WarehouseParallelEnv(config, render_mode=render_mode, **fields)


if hasattr(pettingzoo, "register"):
    pettingzoo.register("aec", "warehouse/Warehouse-v0", entry_point="warehouse_env:env")
    pettingzoo.register("parallel", "warehouse/Warehouse-v0", entry_point="warehouse_env:parallel_env")
