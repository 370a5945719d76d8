"""The calls of :class:`warehouse_env.vector.VectorWarehouse`, each one call of a compiled kernel.

:class:`CompiledCalls` binds the simulator's state and preallocated outputs
once, as the NamedTuples :func:`kernels.step` takes (:class:`Params`,
:class:`Outputs`, :class:`Finals`), so a call passes them without building
anything; the kernel plays the cycle or turn, writes the final infos and
resets the warehouses whose episode ended, and writes the live infos and
every observation in place, warehouse by warehouse. Imported when the first
``vector_env`` is made (numba's start-up stays out of ``import warehouse_env``).
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from warehouse_env.batch import kernels
from warehouse_env.batch.state import Rules, State, rules_of, start_episodes


class Params(NamedTuple):
    """What the config fixes, as :func:`kernels.step` reads it."""

    deltas: np.ndarray
    """intp ``(actions,)``: each action's padded offset."""
    rewards: np.ndarray
    """float64 ``(3,)``: the reward of each outcome (MOVED, BLOCKED, DELIVERED)."""
    rc: np.ndarray
    """int ``(cells, 2)``: the ``(row, col)`` of every padded cell (a lookup instead of a division per robot)."""
    closer: float
    max_cycles: int
    remove: bool
    fixed_agents: bool
    lifelong: bool
    mode: int
    """The observation mode's code (:data:`kernels.MODES`)."""
    park: bool
    pad: int
    rows: int
    cols: int
    width: int


class Outputs(NamedTuple):
    """What a call writes for every warehouse: the flags, the live infos, the observations (flat)."""

    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    active: np.ndarray
    episode_end: np.ndarray
    obs: np.ndarray
    """``(K, N, size)``, or ``(K, 1, size)`` for the robot whose turn it is."""
    obs_masks: np.ndarray
    """The observations' masks with ``mask_in_observation`` (else empty)."""
    position: np.ndarray
    delivery_point: np.ndarray
    masks: np.ndarray
    """The infos' action masks with ``action_mask`` (else empty)."""
    words: np.ndarray
    """``obs`` viewed as int32 words where each observation is whole words (else empty)."""


class Finals(NamedTuple):
    """The ``final_*`` infos of the warehouses whose episode ends."""

    obs: np.ndarray
    masks: np.ndarray
    ret: np.ndarray
    moves: np.ndarray
    collisions: np.ndarray
    delivered: np.ndarray
    deliveries: np.ndarray
    success: np.ndarray
    cycles: np.ndarray
    makespan: np.ndarray
    sum_of_costs: np.ndarray
    throughput: np.ndarray


def check_layouts(records) -> None:
    """An ImportError unless each NamedTuple of ``records`` has the fields :data:`kernels.LAYOUTS` gives its name."""
    for record in records:
        if record._fields != kernels.LAYOUTS[record.__name__]:
            raise ImportError(f"the fields of {record.__name__} are not those of kernels.LAYOUTS: update LAYOUTS in "
                              "warehouse_env/batch/kernels.py with them, so that numba compiles the kernels again")


check_layouts((State, Params, Outputs, Finals))


@lru_cache(maxsize=64)
def params_of(config) -> Params:
    """``config``'s :class:`Params` (cached: computing them costs more than a cycle at small K)."""
    rules = rules_of(config)
    return Params(
        deltas=rules.deltas, rewards=rules.rewards, rc=coordinates(rules.rows, rules.cols, rules.pad, rules.width),
        closer=float(config.reward_closer), max_cycles=config.max_cycles, remove=config.finished == "remove",
        fixed_agents=config.fixed_agents, lifelong=config.lifelong, mode=kernels.MODES[config.observation],
        park=config.finished == "park", pad=rules.pad, rows=rules.rows, cols=rules.cols, width=rules.width,
    )


def coordinates(rows: int, cols: int, pad: int, width: int) -> np.ndarray:
    """int ``(cells, 2)``: the ``(row, col)`` of every padded cell."""
    cells = np.arange((rows + 2 * pad) * width)
    return np.stack([cells // width - pad, cells % width - pad], axis=1)


def reset(rules: Rules, state: State, ks: np.ndarray, rngs: list | None, seeded: bool) -> None:
    """Start new episodes in warehouses ``ks``: the draws of :func:`~warehouse_env.batch.state.start_episodes`,
    then :func:`kernels.reset` (which derives the next task key where ``seeded`` is False)."""
    start_episodes(rules, state, ks, rngs, seeded)
    kernels.reset(ks, state, rules.config.lifelong and not seeded)


def bare(state: State, params: Params) -> tuple[Outputs, Finals]:
    """Outputs and finals that leave out observations, infos and final infos: the rules alone (the benchmarks'
    ``core`` rows). ``episode_end`` is the one info kept."""
    k, n = state.acting.shape
    masks = np.zeros((0, 1, params.deltas.size), dtype=np.int8)
    outputs = Outputs(np.zeros((k, n)), np.zeros((k, n), dtype=bool), np.zeros((k, n), dtype=bool),
                      np.zeros((0, n), dtype=bool), np.zeros(k, dtype=bool), np.zeros((0, 1, 0), dtype=np.int8), masks,
                      np.zeros((0, n, 2), dtype=np.intp), np.zeros((0, n, 2), dtype=np.intp), masks,
                      np.zeros((0, 1, 0), dtype=np.int32))
    none = np.zeros((0, n))
    finals = Finals(np.zeros((0, 1, 0), dtype=np.int8), masks, none, *(none.astype(np.int64),) * 2,
                    none.astype(bool), none.astype(np.int64), np.zeros(0, dtype=bool),
                    *(np.zeros(0, dtype=np.int64),) * 3, np.zeros(0))
    return outputs, finals


def _flat(observations, lead: int, n_actions: int):
    """``(observation (K, lead, size), masks (K, lead, actions) or empty)`` views of a batch of observations."""
    if isinstance(observations, dict):
        obs, masks = observations["observation"], observations["action_mask"]
        return obs.reshape(obs.shape[0], lead, -1), masks.reshape(masks.shape[0], lead, -1)
    return observations.reshape(observations.shape[0], lead, -1), np.zeros((0, 1, n_actions), dtype=np.int8)


def _words(obs: np.ndarray) -> np.ndarray:
    """``obs`` ``(K, R, size)`` viewed as int32 words, where each observation is whole words (else empty)."""
    if obs.shape[2] * obs.itemsize % 4:
        return np.zeros((0, 1, 0), dtype=np.int32)
    return obs.view(np.int32)


class CompiledCalls:
    """``step``, ``step_turn`` and the post-reset refresh of a ``VectorWarehouse`` as single kernel calls.

    ``observations`` and ``turn_observations`` are the simulator's outputs
    (arrays or dicts with ``"action_mask"``), ``infos`` its infos dict; all
    are written in place, never reallocated.
    """

    def __init__(self, rules: Rules, state: State, observations, turn_observations, rewards, terminations,
                 truncations, infos: dict):
        n, actions = rules.n_robots, rules.deltas.size
        self._rules, self._state = rules, state
        self._auto_reset = rules.config.random_maps is None
        self._all = np.arange(state.cycle.size)
        self._params = params_of(rules.config)
        masks = infos["action_mask"].reshape(-1, n, actions) if "action_mask" in infos \
            else np.zeros((0, 1, actions), dtype=np.int8)
        final_obs = {"observation": infos["final_observation"], "action_mask": infos["final_action_mask"]} \
            if "final_action_mask" in infos else infos["final_observation"]
        self._finals = Finals(*_flat(final_obs, n, actions), *(infos[f"final_{name}"] for name in (
            "return", "moves", "collisions", "delivered", "deliveries", "success", "cycles", "makespan",
            "sum_of_costs", "throughput")))
        self._outputs = {}
        for turn, given in ((False, observations), (True, turn_observations)):
            obs, obs_masks = _flat(given, 1 if turn else n, actions)
            self._outputs[turn] = Outputs(rewards, terminations, truncations, infos["active"], infos["episode_end"],
                                          obs, obs_masks, infos["position"], infos["delivery_point"], masks,
                                          _words(obs))

    def reset(self, ks: np.ndarray, rngs: list | None, seeded: bool) -> None:
        """New episodes in warehouses ``ks`` (:func:`reset`), then their live infos and observations."""
        reset(self._rules, self._state, ks, rngs, seeded)
        self.refresh(ks)

    def refresh(self, ks: np.ndarray, turn: bool = False) -> None:
        """Live infos (delivery points included) and observations of warehouses ``ks`` after their reset."""
        kernels.step(ks, 0, True, _NO_ACTIONS, self._state, self._params, self._outputs[turn], self._finals)

    def play(self, actions: np.ndarray, turn: bool, rngs: list | None) -> int:
        """A cycle (``actions`` int ``(K, N)``) or a turn (``(K,)``): 0, or the kernel's error code (nothing changed)."""
        actions = np.ascontiguousarray(actions, dtype=np.intp).reshape(self._all.size, -1)
        outputs = self._outputs[turn]
        code = kernels.step(self._all, 2 if turn else 1, self._auto_reset, actions, self._state, self._params,
                            outputs, self._finals)
        if code or self._auto_reset:
            return code
        over = np.flatnonzero(outputs.episode_end)
        if over.size:
            reset(self._rules, self._state, over, rngs, False)
            self.refresh(over, turn)
        return 0


_NO_ACTIONS = np.zeros((0, 1), dtype=np.intp)
