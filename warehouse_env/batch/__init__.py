"""The batch-first core: the warehouse rules over a leading axis of K warehouses, in numpy or numba.

:mod:`~warehouse_env.batch.rules` holds the state and the moves, cycles and
resets; :mod:`~warehouse_env.batch.observe` the observation modes and the
action mask; :mod:`~warehouse_env.batch.kernels` (imported only where numba
runs them) their compiled hot paths, called through
:mod:`~warehouse_env.batch.compiled`; :mod:`~warehouse_env.batch.backends`
runs a call on the rules' backend (the functions exported here).
:func:`warehouse_env.vector_env` is the public API over them, each of its
calls one compiled call (:class:`~warehouse_env.batch.compiled.CompiledCalls`)
or plain numpy calls (:class:`~warehouse_env.batch.numpy_calls.NumpyCalls`).
"""

from warehouse_env.batch.backends import action_masks, encode, play_cycle, play_turn
from warehouse_env.batch.observe import observation_shape
from warehouse_env.batch.rules import Rules, State, close_cycle, move, new_state, reset, row_col, rules_of

__all__ = [
    "Rules", "State", "action_masks", "close_cycle", "encode", "move", "new_state", "observation_shape",
    "play_cycle", "play_turn", "reset", "row_col", "rules_of",
]
