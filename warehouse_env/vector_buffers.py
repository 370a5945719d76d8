"""The arrays a :class:`~warehouse_env.vector.VectorWarehouse` returns, their copies, and the memory they need.

:func:`new_buffers` allocates the outputs once; the backends' calls write
every one of them in place at each call, so ``copy=True`` hands out
:func:`copied` arrays instead. :func:`checked_nbytes_per_env` sizes a batch
from one warehouse's arrays and refuses, before anything is allocated, a
batch that could not fit in the machine's memory (:func:`memory_limit`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from warehouse_env.batch.state import Rules, State, empty_state

FINAL_ROBOT = ("return", "moves", "collisions", "delivered", "deliveries")
"""The per-robot ``final_*`` infos, in the order of the state's returns, moves, collisions, done and deliveries."""
FINAL_ENV = ("success", "cycles", "makespan", "sum_of_costs", "throughput")
"""The per-warehouse ``final_*`` infos."""
FALLBACK_LIMIT = 2**40
"""The limit, in bytes (1 TiB), where the operating system does not report its physical memory."""


@dataclass
class Buffers:
    """The preallocated outputs of ``num_envs`` warehouses, overwritten in place by every call.

    ``observations`` ``(num_envs, robots, *observation_shape)`` and
    ``turn_observations`` ``(num_envs, *observation_shape)`` (dicts of
    ``"observation"`` and ``"action_mask"`` with ``mask_in_observation``);
    ``rewards`` float64, ``terminations`` and ``truncations`` bool
    ``(num_envs, robots)``; ``infos``, the flat dict of arrays of
    :class:`~warehouse_env.vector.VectorWarehouse` (some of them the
    :class:`~warehouse_env.batch.state.State`'s own counters).
    """

    observations: np.ndarray | dict
    turn_observations: np.ndarray | dict
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    infos: dict

    def nbytes(self, state: State) -> int:
        """Bytes of these arrays and ``state``'s together, each array counted once."""
        arrays = [*state, self.rewards, self.terminations, self.truncations]
        for item in (self.observations, self.turn_observations, *self.infos.values()):
            arrays += list(item.values()) if isinstance(item, dict) else [item]
        return sum(a.nbytes for a in {id(a): a for a in arrays}.values())


def new_buffers(rules: Rules, state: State, observation_shape: tuple[int, ...], observation_dtype) -> Buffers:
    """The outputs of the warehouses of ``state`` (observations of ``observation_shape`` and dtype)."""
    config = rules.config
    k, n = state.acting.shape

    def observations(lead: tuple[int, ...]):
        obs = np.zeros(lead + observation_shape, dtype=observation_dtype)
        if config.mask_in_observation:
            return {"observation": obs, "action_mask": np.zeros(lead + (config.n_actions,), dtype=np.int8)}
        return obs

    infos = {
        "position": np.zeros((k, n, 2), dtype=np.intp), "delivery_point": np.zeros((k, n, 2), dtype=np.intp),
        "moves": state.moves, "collisions": state.collisions, "delivered": state.done,
        "deliveries": state.deliveries, "return": state.returns,
        "active": np.zeros((k, n), dtype=bool), "episode_end": np.zeros(k, dtype=bool), "agent": state.turn,
    }
    if config.action_mask:
        infos["action_mask"] = np.zeros((k, n, config.n_actions), dtype=np.int8)
    final = observations((k, n))
    if config.mask_in_observation:
        infos["final_observation"], infos["final_action_mask"] = final.values()
    else:
        infos["final_observation"] = final
    for name, like in zip(FINAL_ROBOT, (state.returns, state.moves, state.collisions, state.done, state.deliveries)):
        infos[f"final_{name}"] = np.zeros_like(like)
    for name in FINAL_ENV:
        infos[f"final_{name}"] = np.zeros(k, dtype={"success": bool, "throughput": np.float64}.get(name, np.int64))
    return Buffers(observations((k, n)), observations((k,)), np.zeros((k, n)), np.zeros((k, n), dtype=bool),
                   np.zeros((k, n), dtype=bool), infos)


def copied(item):
    """A copy of an output: an array, or a dict of arrays (observations) as a new dict of copies."""
    if isinstance(item, dict):
        return {key: value.copy() for key, value in item.items()}
    return item.copy()


def copied_infos(infos: dict) -> dict:
    """A new dict of copies of ``infos``; the ``final_*`` arrays are copied only in the rows where
    ``episode_end`` is True (the only valid ones) and zero elsewhere.

    ``final_observation`` is as big as the observations and rarely valid: a
    zeroed array (``np.zeros``; a big one is fresh pages, not written until
    used) with the few valid rows copied in costs less than a full copy.
    """
    rows = np.flatnonzero(infos["episode_end"])
    out = {}
    for key, value in infos.items():
        if key.startswith("final_"):
            out[key] = np.zeros(value.shape, value.dtype)
            if rows.size:
                out[key][rows] = value[rows]
        else:
            out[key] = value.copy()
    return out


def memory_limit() -> tuple[int, str]:
    """The most bytes a batch may hold, and what that is: the machine's physical memory (``os.sysconf``), or
    :data:`FALLBACK_LIMIT` where the system does not report it."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "this machine's physical memory"
    except (AttributeError, ValueError, OSError):  # no os.sysconf (Windows), or not these names
        return FALLBACK_LIMIT, "the fixed limit used where the system does not report its memory"


def checked_nbytes_per_env(rules: Rules, num_envs: int, observation_shape: tuple[int, ...],
                           observation_dtype) -> int:
    """Bytes one warehouse holds (its state and outputs); a ``ValueError`` if ``num_envs`` of them pass
    :func:`memory_limit`, raised before any of their arrays is allocated."""
    one = empty_state(rules, 1)
    per_env = new_buffers(rules, one, observation_shape, observation_dtype).nbytes(one)
    need, (limit, what) = per_env * num_envs, memory_limit()
    if need > limit:
        raise ValueError(
            f"num_envs={num_envs:,} needs {need:,} bytes ({need / 2**30:,.1f} GiB: {per_env:,} per warehouse "
            f"of this config), more than the {limit:,} bytes ({limit / 2**30:,.1f} GiB) of {what}: pass a "
            f"smaller num_envs (at most {limit // per_env:,}), or step several smaller batches in turn"
        )
    return per_env
