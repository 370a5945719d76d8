"""TorchRL: the warehouse as a TorchRL ``EnvBase``, through TorchRL's own ``PettingZooWrapper``.

``make_env(...)`` wraps the parallel env with the flags its episodes need.
With TorchRL's defaults for a parallel env (``done_on_any=True``) the env is
declared done, and reset, when the *first* robot delivers; a robot that leaves
``agents`` needs ``use_mask=True``. TorchRL's AEC path does not work here: it
steps the selected robot with a sampled action even once that robot is
terminated, where PettingZoo's protocol requires None.

What TorchRL sees, one group ``"robots"`` of all robots (batch dim n_robots):

* ``("robots", "observation")``: the env's observation (``flatten=True`` for
  MLP policies such as ``MultiAgentMLP``);
* ``("robots", "action_mask")``: bool ``(n_robots, 4)``, the moves not
  blocked by walls or obstacles; the categorical action spec carries it too;
* ``("robots", "mask")``: False for robots whose episode has ended; from then
  on they read zeros (set ``loss.loss_mask_key = ("robots", "mask")``);
* ``("robots", "done" | "terminated" | "truncated")`` per robot, and the root
  ``"done"`` once every robot is done (all delivered, or ``max_cycles``);
* ``("robots", "info", key)``: the env's infos (position, moves, ...).
"""

from __future__ import annotations

import warnings

from warehouse_env.config import WarehouseConfig

GROUP = "robots"
"""The name of the one agent group (all robots, in turn order)."""


def make_env(config: WarehouseConfig | None = None, *, seed: int | None = None, device=None, **fields):
    """A ``torchrl.envs.PettingZooWrapper`` over ``warehouse_env.parallel_env(config, **fields)``.

    ``config`` and ``fields`` are those of ``warehouse_env.parallel_env``;
    ``action_mask`` defaults to True here (pass ``action_mask=False`` to drop
    ``("robots", "action_mask")``). ``seed`` seeds the first reset, ``device``
    is TorchRL's. Wrap it in ``SerialEnv`` / ``ParallelEnv`` for several copies.
    """
    import torchrl
    from torchrl.envs import PettingZooWrapper

    from warehouse_env import parallel_env

    env = parallel_env(config, **{"action_mask": True, **fields})
    masked = env.config.action_mask or env.config.mask_in_observation
    if masked and not env.config.fixed_agents and _version(torchrl.__version__) < (0, 13):
        raise ValueError(
            f"torchrl {torchrl.__version__} fails (KeyError) on the action mask of a robot that has left "
            "(fixed in torchrl 0.13): upgrade torchrl, or pass fixed_agents=True (finished robots stay as "
            "no-ops), or drop the mask (action_mask=False, mask_in_observation=False)"
        )
    with warnings.catch_warnings():
        # A notice, on every construction, that TorchRL's own tests use another PettingZoo, and
        # torch's note that the env's cached action masks are read-only (TorchRL copies them).
        warnings.filterwarnings("ignore", message="PettingZoo in TorchRL is tested")
        warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
        return PettingZooWrapper(
            env,
            group_map={GROUP: list(env.possible_agents)},
            use_mask=True,
            done_on_any=False,
            categorical_actions=True,
            seed=seed,
            device=device,
        )


def _version(text: str) -> tuple[int, ...]:
    """``"0.11.1"`` -> ``(0, 11)``: the release's major and minor numbers."""
    return tuple(int(part) for part in text.split(".")[:2])
