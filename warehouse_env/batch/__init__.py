"""The batch core: the warehouse rules over a leading axis of K warehouses, compiled with numba.

:mod:`~warehouse_env.batch.state` holds the state and what a config fixes;
:mod:`~warehouse_env.batch.kernels` the rules over it, compiled (imported
when the first ``vector_env`` is made), called through
:mod:`~warehouse_env.batch.compiled`; :mod:`~warehouse_env.batch.features`
the shared policy's features over the same state.
:func:`warehouse_env.vector_env` is the public API over them, each of its
calls one compiled call (:class:`~warehouse_env.batch.compiled.CompiledCalls`).
"""

from warehouse_env.batch.state import Rules, State, new_state, observation_shape, rules_of

__all__ = ["Rules", "State", "new_state", "observation_shape", "rules_of"]
