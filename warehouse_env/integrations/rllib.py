"""RLlib (new API stack): a ``MultiAgentEnv`` over the warehouse's parallel env, and a Ray start on loopback.

``WarehouseMultiAgentEnv`` is what ``PPOConfig().environment(...)`` takes; its
``env_config`` holds ``WarehouseConfig`` fields, plus ``"config"`` for a base
config (``{"config": warehouse_env.paper_case(3), "max_cycles": 50}``). It
differs from RLlib's ``ParallelPettingZooEnv`` in these ways:

* The episode ends exactly when no robot is left, however each robot ended:
  ``terminateds["__all__"]`` is True when every robot delivered,
  ``truncateds["__all__"]`` when time ran out first (RLlib's wrapper computes
  each from ``all()`` over its own dict, so an episode where one robot
  delivers and another is truncated in the same last cycle never ends). Each
  robot keeps its own flag.
* Observations default to ``flatten=True``: float32 vectors, which RLlib's
  default MLP encoder takes (it refuses 2-D boxes and has no default CNN for
  the ``local`` view). With ``flatten=False`` the ``channels`` and ``local``
  planes come channels-last ``(rows, cols, C)``, the layout of RLlib's CNN
  encoders.
* ``mask_in_observation=True`` gives ``{"observations": ..., "action_mask":
  float32 (4,)}`` (``(5,)`` with the wait action), the layout of RLlib's
  ``ray.rllib.examples.rl_modules.classes.action_masking_rlm.ActionMaskingTorchRLModule``.
* ``render()`` returns the env's frame (``render_mode="rgb_array"`` or ``"ansi"``).
* Each step's infos are fresh dicts (RLlib's episodes keep every step's infos;
  the env updates one dict per robot in place).

Importing this module does not import ray, so :func:`init_ray` can set Ray's
environment first; the class is built on first access.
"""

from __future__ import annotations

import os
import sys

import numpy as np
from gymnasium import spaces

from warehouse_env.env import WarehouseParallelEnv

LOOPBACK_ENVIRONMENT = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}
"""Set before ``import ray`` for a Ray instance that binds to 127.0.0.1 only (Ray's single-machine
mode); ``ray.init(_node_ip_address="127.0.0.1")`` alone still listens on the machine's other addresses."""


def init_ray(address: str | None = None, *, num_cpus: int | None = None, hash_seed: int | None = 0):
    """Start a Ray instance on this machine, every socket on 127.0.0.1, or connect to ``address``; return ``ray``.

    Without ``address`` this sets :data:`LOOPBACK_ENVIRONMENT` (inherited by
    Ray's processes) and refuses to start if ray was imported before without
    it. With ``address`` (``"HEAD_IP:6379"``, ``"auto"``) it joins that
    cluster as any ``ray.init(address=...)`` does.

    ``hash_seed`` is the ``PYTHONHASHSEED`` of every Ray worker this job
    starts (its env runners), given as ``runtime_env={"env_vars": ...}``:
    RLlib batches each step's robots in the order of a ``set`` of their
    names, which follows the process's string hashes, so a worker with a
    random hash seed hands the policy's random draws to the robots in a
    random order and a seeded run is not reproduced. None leaves the
    workers' hash seeds random. The driver's own hash seed (it samples with
    ``num_env_runners=0``) is fixed only by starting Python with
    ``PYTHONHASHSEED`` set.
    """
    if hash_seed is not None and (isinstance(hash_seed, bool) or not isinstance(hash_seed, int)
                                  or not 0 <= hash_seed <= 4294967295):
        raise ValueError(f"hash_seed must be None or an int in 0..4294967295 (PYTHONHASHSEED), got {hash_seed!r}")
    runtime_env = None if hash_seed is None else {"env_vars": {"PYTHONHASHSEED": str(hash_seed)}}
    if address is None:
        if "ray" not in sys.modules:
            os.environ.update(LOOPBACK_ENVIRONMENT)
        import ray
        from ray._private import ray_constants

        if ray_constants.ENABLE_RAY_CLUSTER:
            raise RuntimeError(
                "ray was imported before RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 was set, so a local Ray "
                "would listen on every address of this machine: call init_ray() before importing ray, "
                "or set RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 in the environment"
            )
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, _node_ip_address="127.0.0.1",
                 runtime_env=runtime_env)
    else:
        import ray

        ray.init(address=address, runtime_env=runtime_env)
    return ray


def _copied(infos: dict) -> dict:
    """Fresh info dicts: the env updates each robot's info dict in place, and RLlib's episodes keep every step's."""
    return {agent: dict(info) for agent, info in infos.items()}


def __getattr__(name: str):
    if name != "WarehouseMultiAgentEnv":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    cls = _build_env_class()
    globals()[name] = cls
    return cls


def _build_env_class():
    from ray.rllib.env.multi_agent_env import MultiAgentEnv

    class WarehouseMultiAgentEnv(MultiAgentEnv):
        """The warehouse's parallel env as an RLlib ``MultiAgentEnv``: one ``step`` is one cycle.

        ``config``: ``WarehouseConfig`` fields (``flatten`` defaults to True),
        and ``"config"`` for a base ``WarehouseConfig``; RLlib passes its
        ``env_config`` here. ``par_env`` is the wrapped
        :class:`~warehouse_env.WarehouseParallelEnv` (``episode_summary()``;
        ``par_env.agents``: the robots still acting). ``agents`` lists the
        robots of the latest step's dicts, those that just ended included, as
        RLlib's env checker expects.
        """

        def __init__(self, config: dict | None = None):
            super().__init__()
            fields = {"flatten": True, **(config or {})}
            self.par_env = WarehouseParallelEnv(fields.pop("config", None), **fields)
            settings = self.par_env.config
            self.render_mode = settings.render_mode
            self._masked = settings.mask_in_observation
            self._channels_last = not settings.flatten and settings.observation != "paper"
            inner = self.par_env.observation_space(self.par_env.possible_agents[0])
            space = self._image_space(inner["observation"] if self._masked else inner)
            if self._masked:
                space = spaces.Dict({"observations": space,
                                     "action_mask": spaces.Box(0.0, 1.0, (settings.n_actions,), np.float32)})
            self.possible_agents = list(self.par_env.possible_agents)
            self.agents = []
            self.observation_spaces = dict.fromkeys(self.possible_agents, space)
            self.action_spaces = {a: self.par_env.action_space(a) for a in self.possible_agents}

        def reset(self, *, seed: int | None = None, options: dict | None = None):
            observations, infos = self.par_env.reset(seed=seed, options=options)
            self.agents = list(self.par_env.agents)
            return self._convert(observations), _copied(infos)

        def step(self, action_dict: dict):
            observations, rewards, terminateds, truncateds, infos = self.par_env.step(action_dict)
            self.agents = list(observations)
            over = not self.par_env.agents
            terminateds["__all__"] = over and self.par_env.episode_summary()["success"]
            truncateds["__all__"] = over and not terminateds["__all__"]
            return self._convert(observations), rewards, terminateds, truncateds, _copied(infos)

        def render(self):
            return self.par_env.render()

        def close(self):
            self.par_env.close()

        def _image_space(self, box: spaces.Box) -> spaces.Box:
            if not self._channels_last:
                return box
            return spaces.Box(np.moveaxis(box.low, 0, -1), np.moveaxis(box.high, 0, -1), dtype=box.dtype)

        def _image(self, x: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(np.moveaxis(x, 0, -1)) if self._channels_last else x

        def _convert(self, observations: dict) -> dict:
            if not self._masked:
                return {a: self._image(x) for a, x in observations.items()}
            return {
                a: {"observations": self._image(x["observation"]), "action_mask": x["action_mask"].astype(np.float32)}
                for a, x in observations.items()
            }

    WarehouseMultiAgentEnv.__module__ = __name__
    WarehouseMultiAgentEnv.__qualname__ = "WarehouseMultiAgentEnv"
    return WarehouseMultiAgentEnv
