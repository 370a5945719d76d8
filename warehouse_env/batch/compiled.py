"""The numba backend: :class:`warehouse_env.vector.VectorWarehouse`'s calls and the core's cycles as :func:`kernels.step`.

:class:`CompiledCalls` binds the simulator's state and preallocated outputs
once, as the tuples the kernel takes, so a call passes them without building
anything; the kernel plays the cycle or turn, writes the final infos and
resets the warehouses whose episode ended, and writes the live infos and
every observation in place, warehouse by warehouse. Imported only where
numba runs it.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from warehouse_env.batch import kernels
from warehouse_env.batch.rules import Rules, State, reset, rules_of


def play(rules, state, actions, rewards, terminations, truncations, whole_cycle: bool):
    """``play_cycle`` (``actions`` ``(K, N)``) or ``play_turn`` (``(K, 1)``): :func:`kernels.step` without
    observations; the warehouses whose episode is over."""
    k, n = state.acting.shape
    over, active = np.empty(k, dtype=bool), np.empty((0, n), dtype=bool)
    outputs = (rewards, terminations, truncations, active, over, _NO_OBS, NO_MASKS, _NO_CELLS, _NO_CELLS, NO_MASKS,
               NO_WORDS)
    code = kernels.step(np.arange(k), 1 if whole_cycle else 2, False, np.ascontiguousarray(actions, dtype=np.intp),
                        state_arguments(state), rules_arguments(rules.config), outputs, _NO_FINALS)
    if code == 1:
        raise ValueError("actions must be in 0..3 (0 right, 1 left, 2 up, 3 down)")
    if code == 2:
        raise RuntimeError("a cycle is under way (play_turn was called): finish it with play_turn before play_cycle")
    return np.flatnonzero(over)


def state_arguments(state) -> tuple:
    """The :class:`State`'s arrays as :func:`kernels.step` takes them."""
    distances = np.zeros((0, 0, 0), dtype=np.int32) if state.distances is None else state.distances
    return (state.turn, state.grid, state.positions, state.goals, distances, state.done, state.acting, state.moves,
            state.collisions, state.returns, state.delivered_cycle, state.cycle, state.arrived, state.walls,
            state.spawns, state.first_goals, state.deliveries, state.draws, state.task_key, state.tasks,
            state.task_count)


@lru_cache(maxsize=64)
def rules_arguments(config) -> tuple:
    """``(deltas, rewards and reward_closer, params, coordinates)`` of ``config``'s rules, as :func:`kernels.step`
    takes them
    (cached: computing them costs more than a cycle at small K)."""
    rules = rules_of(config, "numpy")
    params = np.array([config.finished == "remove", config.max_cycles, config.fixed_agents, kernels.MODES[config.observation],
                       config.finished == "park", rules.pad, rules.rows, rules.cols, rules.width, config.lifelong],
                      dtype=np.int64)
    table = np.append(rules.rewards, float(config.reward_closer))
    return rules.deltas, table, params, coordinates(rules.rows, rules.cols, rules.pad, rules.width)


def coordinates(rows: int, cols: int, pad: int, width: int) -> np.ndarray:
    """int ``(cells, 2)``: the ``(row, col)`` of every padded cell (a lookup instead of a division per robot)."""
    cells = np.arange((rows + 2 * pad) * width)
    return np.stack([cells // width - pad, cells % width - pad], axis=1)


NO_MASKS = np.zeros((0, 1, 4), dtype=np.int8)
"""Masks left out (:func:`kernels.step` writes none)."""
NO_WORDS = np.zeros((0, 1, 0), dtype=np.int32)
_NO_OBS = np.zeros((0, 1, 0), dtype=np.int8)
_NO_CELLS = np.zeros((0, 1, 2), dtype=np.intp)
_NO_FINALS = (_NO_OBS, NO_MASKS, np.zeros((0, 1)), *(np.zeros((0, 1), dtype=np.int64),) * 2,
              np.zeros((0, 1), dtype=bool), np.zeros(0, dtype=bool), *(np.zeros(0, dtype=np.int64),) * 3,
              np.zeros((0, 1), dtype=np.int64), np.zeros(0))


def _flat(observations, lead: int):
    """``(observation (K, lead, size), masks (K, lead, 4) or empty)`` views of a batch of observations."""
    if isinstance(observations, dict):
        obs, masks = observations["observation"], observations["action_mask"]
        return obs.reshape(obs.shape[0], lead, -1), masks.reshape(masks.shape[0], lead, -1)
    return observations.reshape(observations.shape[0], lead, -1), NO_MASKS


def _words(obs: np.ndarray) -> np.ndarray:
    """``obs`` ``(K, R, size)`` viewed as int32 words, where each observation is whole words (else empty)."""
    if obs.shape[2] * obs.itemsize % 4:
        return NO_WORDS
    return obs.view(np.int32)


class CompiledCalls:
    """``step``, ``step_turn`` and the post-reset refresh of a ``VectorWarehouse`` as single kernel calls.

    ``observations`` and ``turn_observations`` are the simulator's outputs
    (arrays or dicts with ``"action_mask"``), ``infos`` its infos dict; all
    are written in place, never reallocated.
    """

    def __init__(self, rules: Rules, state: State, observations, turn_observations, rewards, terminations,
                 truncations, infos: dict):
        n = rules.n_robots
        self._rules, self._state = rules, state
        self._auto_reset = rules.config.random_maps is None
        self._all = np.arange(state.cycle.size)
        self._state_args, self._rules_args = state_arguments(state), rules_arguments(rules.config)
        masks = infos["action_mask"].reshape(-1, n, rules.deltas.size) if "action_mask" in infos else NO_MASKS
        final_obs = {"observation": infos["final_observation"], "action_mask": infos["final_action_mask"]} \
            if "final_action_mask" in infos else infos["final_observation"]
        self._finals = (*_flat(final_obs, n), *(infos[f"final_{name}"] for name in (
            "return", "moves", "collisions", "delivered", "success", "cycles", "makespan", "sum_of_costs",
            "deliveries", "throughput")))
        live = (rewards, terminations, truncations, infos["active"], infos["episode_end"])
        self._outputs = {}
        for turn, given in ((False, observations), (True, turn_observations)):
            obs, obs_masks = _flat(given, 1 if turn else n)
            self._outputs[turn] = (*live, obs, obs_masks, infos["position"], infos["delivery_point"], masks, _words(obs))

    def refresh(self, ks: np.ndarray, turn: bool = False) -> None:
        """Live infos (delivery points included) and observations of warehouses ``ks`` after their reset."""
        kernels.step(ks, 0, True, _NO_ACTIONS, self._state_args, self._rules_args, self._outputs[turn], self._finals)

    def play(self, actions: np.ndarray, turn: bool, rngs: list | None) -> int:
        """A cycle (``actions`` int ``(K, N)``) or a turn (``(K,)``): 0, or the kernel's error code (nothing changed)."""
        actions = np.ascontiguousarray(actions, dtype=np.intp).reshape(self._all.size, -1)
        outputs = self._outputs[turn]
        code = kernels.step(self._all, 2 if turn else 1, self._auto_reset, actions, self._state_args,
                            self._rules_args, outputs, self._finals)
        if code or self._auto_reset:
            return code
        over = np.flatnonzero(outputs[4])
        if over.size:
            reset(self._rules, self._state, over, rngs)
            self.refresh(over, turn)
        return 0


_NO_ACTIONS = np.zeros((0, 1), dtype=np.intp)
