"""The batch core's calls on the rules' backend: the numba kernels, or the numpy functions of rules and observe.

Each function takes and returns what its numpy namesake in
:mod:`~warehouse_env.batch.rules` or :mod:`~warehouse_env.batch.observe` does,
with the same results; where ``rules.backend`` is ``"numba"`` it runs the
compiled kernel instead (:mod:`~warehouse_env.batch.compiled`, imported only
then, since numba is an optional dependency).
"""

from __future__ import annotations

import numpy as np

from warehouse_env.batch import observe
from warehouse_env.batch import rules as plain
from warehouse_env.batch.rules import Rules, State


def play_cycle(rules: Rules, state: State, actions: np.ndarray, rewards: np.ndarray, terminations: np.ndarray,
               truncations: np.ndarray) -> np.ndarray:
    """One whole cycle in every warehouse (:func:`warehouse_env.batch.rules.play_cycle`)."""
    if rules.backend == "numba":
        from warehouse_env.batch import compiled

        return compiled.play(rules, state, actions, rewards, terminations, truncations, whole_cycle=True)
    return plain.play_cycle(rules, state, actions, rewards, terminations, truncations)


def play_turn(rules: Rules, state: State, actions: np.ndarray, rewards: np.ndarray, terminations: np.ndarray,
              truncations: np.ndarray) -> np.ndarray:
    """One turn in every warehouse (:func:`warehouse_env.batch.rules.play_turn`)."""
    if rules.backend == "numba":
        from warehouse_env.batch import compiled

        return compiled.play(rules, state, actions[:, None], rewards, terminations, truncations, whole_cycle=False)
    return plain.play_turn(rules, state, actions, rewards, terminations, truncations)


def encode(rules: Rules, state: State, ks: np.ndarray, robots: np.ndarray, out: np.ndarray) -> None:
    """Write the observation of robot ``robots[j]`` of warehouse ``ks[j]`` into ``out[j]``
    (:func:`warehouse_env.batch.observe.encode`)."""
    if rules.backend == "numba":
        from warehouse_env.batch import compiled, kernels

        config = rules.config
        kernels.encode(ks, robots, kernels.MODES[config.observation], config.finished == "park", state.grid,
                       state.positions, state.goals, state.done, compiled.rules_arguments(config)[3], rules.pad,
                       rules.rows, rules.cols, rules.width, out.reshape(ks.size, 1, -1))
        return
    observe.encode(rules, state, ks, robots, out)


def action_masks(rules: Rules, state: State, ks: np.ndarray, robots: np.ndarray) -> np.ndarray:
    """int8 ``(M, 4)`` action masks (:func:`warehouse_env.batch.observe.action_masks`)."""
    if rules.backend == "numba":
        from warehouse_env.batch import kernels

        out = np.empty((ks.size, rules.deltas.size), dtype=np.int8)
        kernels.action_masks(ks, robots, state.positions, state.walls, rules.deltas, out.reshape(ks.size, 1, -1))
        return out
    return observe.action_masks(rules, state, ks, robots)
