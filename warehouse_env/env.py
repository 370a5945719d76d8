"""The PettingZoo front ends under one name: the AEC env and its parallel form (and ``make_config``).

The classes live in :mod:`warehouse_env.aec` and :mod:`warehouse_env.parallel`
over the shared :mod:`warehouse_env.adapter`; this module keeps the import
path ``warehouse_env.env`` that code written against earlier versions uses.
"""

from warehouse_env.adapter import make_config
from warehouse_env.aec import WarehouseEnv
from warehouse_env.parallel import WarehouseParallelEnv

__all__ = ["WarehouseEnv", "WarehouseParallelEnv", "make_config"]
