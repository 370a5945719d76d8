"""BenchMARL: the warehouse as a BenchMARL task, for any of its discrete-action algorithms.

``WarehouseTask.WAREHOUSE.get_task()`` is the env's defaults (the report's
case 5); ``get_task({"max_cycles": 100, ...})`` takes any ``WarehouseConfig``
fields. Like BenchMARL's own PettingZoo tasks, it is TorchRL's
``PettingZooWrapper`` over the parallel env (``integrations.torchrl.make_env``),
one group ``"robots"``.

The task always sets two options. ``flatten=True``: BenchMARL's models (MLP)
take 1-D float observations. ``fixed_agents=True``: finished robots stay as
no-ops until the episode ends, because BenchMARL's evaluation stops at the
first robot that is done, and because the torchrl that BenchMARL needs (< 0.12)
fails on the action mask of a robot that has left. The action mask is on by
default (``action_mask=True``); BenchMARL's algorithms apply it. With
``render_mode="rgb_array"`` BenchMARL's evaluation records videos.
"""

from __future__ import annotations

try:
    from benchmarl.environments.common import Task
    from benchmarl.environments.pettingzoo.common import PettingZooClass
except ImportError as error:
    raise ImportError(
        'warehouse_env.integrations.benchmarl needs BenchMARL: pip install "warehouse-env[benchmarl]"'
    ) from error

from warehouse_env.config import WarehouseConfig
from warehouse_env.integrations.torchrl import make_env

REQUIRED = {"flatten": True, "fixed_agents": True}
"""The options the task sets, whatever its config says (see the module docstring)."""
DEFAULTS = {"action_mask": True}
"""The task's defaults where they differ from the env's; a task config may change them."""


class WarehouseClass(PettingZooClass):
    """The task built from a config dict of ``WarehouseConfig`` fields (checked at construction)."""

    def __init__(self, name: str, config: dict | None):
        super().__init__(name, config)
        clash = sorted(k for k, v in self.config.items() if k in REQUIRED and v != REQUIRED[k])
        if clash:
            raise ValueError(
                f"the BenchMARL task needs {', '.join(f'{k}={REQUIRED[k]}' for k in clash)} (BenchMARL's "
                "MLPs take 1-D observations; its evaluation ends an episode at the first robot done): "
                f"leave {', '.join(clash)} out of the task config"
            )
        self.warehouse_config = WarehouseConfig(**{**DEFAULTS, **self.config, **REQUIRED})

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None, device):
        config = self.warehouse_config
        return lambda: make_env(config, seed=seed, device=device, action_mask=config.action_mask)

    def supports_continuous_actions(self) -> bool:
        return False

    def supports_discrete_actions(self) -> bool:
        return True

    def has_state(self) -> bool:
        return False

    def has_render(self, env) -> bool:
        return self.warehouse_config.render_mode == "rgb_array"

    def max_steps(self, env) -> int:
        return self.warehouse_config.max_cycles

    @staticmethod
    def env_name() -> str:
        return "warehouse"


class WarehouseTask(Task):
    """The enum of this environment's BenchMARL tasks: one, ``WAREHOUSE``."""

    WAREHOUSE = None

    @staticmethod
    def associated_class():
        return WarehouseClass

    def get_from_yaml(self, path: str | None = None) -> WarehouseClass:
        """The task configured by the yaml file at ``path``; with no path, the defaults (no yaml ships)."""
        return self.get_task(config={}) if path is None else super().get_from_yaml(path)
