"""The numpy backend of :class:`warehouse_env.vector.VectorWarehouse`: each call as plain numpy calls over the batch.

:class:`NumpyCalls` has the interface of
:class:`~warehouse_env.batch.compiled.CompiledCalls` (``play`` and
``refresh``) and writes the same arrays with the same values, through
:mod:`~warehouse_env.batch.rules` and :mod:`~warehouse_env.batch.observe`.
"""

from __future__ import annotations

import numpy as np

from warehouse_env.batch.observe import action_masks, encode, observation_shape
from warehouse_env.batch.rules import Rules, State, play_cycle, play_turn, reset, row_col

FINAL_ROBOT = ("return", "moves", "collisions", "delivered", "deliveries")
"""The per-robot ``final_*`` infos, in the order of the state's returns, moves, collisions, done and deliveries."""


class NumpyCalls:
    """``step``, ``step_turn`` and the post-reset refresh of a ``VectorWarehouse`` in numpy (arguments as
    :class:`~warehouse_env.batch.compiled.CompiledCalls`)."""

    def __init__(self, rules: Rules, state: State, observations, turn_observations, rewards, terminations,
                 truncations, infos: dict):
        self._rules, self._state, self._infos = rules, state, infos
        self._obs, self._turn_obs = observations, turn_observations
        self._flags = (rewards, terminations, truncations)
        k, n = state.acting.shape
        self._all = np.arange(k)
        self._every_robot = (self._all.repeat(n), np.tile(np.arange(n), k))
        """``(ks, robots)`` listing every robot of every warehouse, warehouse by warehouse."""
        self._mode_shape, self._mode_dtype = observation_shape(rules)

    def refresh(self, ks: np.ndarray) -> None:
        """Live infos (delivery points included) and observations of warehouses ``ks`` after their reset."""
        self._update_infos(ks)
        self._observe_all(ks, self._obs)

    def play(self, actions: np.ndarray, turn: bool, rngs: list | None) -> int:
        """A cycle (``actions`` int ``(K, N)``) or a turn (``(K,)``): 0, or 1 (an action not in 0..3), 2 (a cycle
        under way, for a cycle); nothing changed then."""
        state = self._state
        if actions.size and not 0 <= actions.min() <= actions.max() < self._rules.deltas.size:
            return 1
        if not turn and (state.turn != state.acting.argmax(axis=1)).any():
            return 2
        self._infos["active"][:] = state.acting
        play = play_turn if turn else play_cycle
        self._finish(play(self._rules, state, actions, *self._flags), rngs)
        if turn:
            self._observe(self._all, state.turn, self._turn_obs)
        else:
            self._observe_all(self._all, self._obs)
        return 0

    def _finish(self, over: np.ndarray, rngs: list | None) -> None:
        """The episodes of warehouses ``over`` ended: their final infos, then auto-reset; the live infos."""
        state, infos = self._state, self._infos
        infos["episode_end"][:] = False
        if over.size:
            infos["episode_end"][over] = True
            final = _like(self._obs, over.size)
            self._observe_all(over, final)
            if isinstance(final, dict):
                infos["final_observation"][over], infos["final_action_mask"][over] = final.values()
            else:
                infos["final_observation"][over] = final
            for name, value in zip(FINAL_ROBOT, (state.returns, state.moves, state.collisions, state.done,
                                                 state.deliveries)):
                infos[f"final_{name}"][over] = value[over]
            success = state.done[over].all(axis=1)
            infos["final_success"][over] = success
            infos["final_cycles"][over] = state.cycle[over]
            infos["final_makespan"][over] = np.where(success, state.delivered_cycle[over].max(axis=1), -1)
            infos["final_sum_of_costs"][over] = np.where(success, state.moves[over].sum(axis=1), -1)
            cycles = state.cycle[over]
            infos["final_throughput"][over] = state.deliveries[over].sum(axis=1) / np.maximum(cycles, 1)
            reset(self._rules, state, over, rngs)
        self._update_infos(over)

    def _update_infos(self, reset: np.ndarray) -> None:
        """Refresh the live infos; the delivery points only of warehouses ``reset`` (one-shot tasks change them only
        there)."""
        infos, rules, state = self._infos, self._rules, self._state
        if rules.config.lifelong:
            row_col(rules, state.goals, out=infos["delivery_point"])
        else:
            infos["delivery_point"][reset] = row_col(rules, state.goals[reset])
        row_col(rules, state.positions, out=infos["position"])
        if "action_mask" in infos:
            masks = action_masks(rules, state, *self._every_robot)
            infos["action_mask"][:] = masks.reshape(infos["action_mask"].shape)

    def _observe_all(self, ks: np.ndarray, out) -> None:
        """Every robot's observation in warehouses ``ks`` into ``out`` ``(len(ks), robots, ...)``."""
        n = self._rules.n_robots
        if ks is self._all:
            self._observe(*self._every_robot, out)
        else:
            self._observe(ks.repeat(n), np.tile(np.arange(n), ks.size), out)

    def _observe(self, ks: np.ndarray, robots: np.ndarray, out) -> None:
        """Robot ``robots[j]`` of warehouse ``ks[j]``'s observation into ``out``, viewed as ``(len(ks), ...)``."""
        if isinstance(out, dict):
            mask = out["action_mask"]
            mask.reshape(ks.size, -1)[:] = action_masks(self._rules, self._state, ks, robots)
            out = out["observation"]
        target = out.reshape(ks.size, *self._mode_shape) if out.dtype == self._mode_dtype else None
        if target is None:
            target = np.empty((ks.size, *self._mode_shape), dtype=self._mode_dtype)
            encode(self._rules, self._state, ks, robots, target)
            out.reshape(ks.size, -1)[:] = target.reshape(ks.size, -1)
        else:
            encode(self._rules, self._state, ks, robots, target)


def _like(observations, lead: int):
    """Zeroed observations shaped as ``observations`` (an array or a dict of arrays) with ``lead`` warehouses."""
    if isinstance(observations, dict):
        return {key: np.zeros((lead, *value.shape[1:]), dtype=value.dtype) for key, value in observations.items()}
    return np.zeros((lead, *observations.shape[1:]), dtype=observations.dtype)
