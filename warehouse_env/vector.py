"""The batch simulator: K warehouses stepped together, a cycle or a turn per call.

:func:`vector_env` is the public entry point; :class:`VectorWarehouse` drives
the batch core (:mod:`warehouse_env.batch`), so its rules are the envs'. Its
spaces are made in :mod:`warehouse_env.vector_spaces`; its outputs, their
copies and the size limit in :mod:`warehouse_env.vector_buffers`.
"""

from __future__ import annotations

import functools
from typing import Literal

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from warehouse_env import batch
from warehouse_env.adapter import WarehouseAdapter, actions_text
from warehouse_env.batch.features import Boards, boards_of
from warehouse_env.config import WarehouseConfig
from warehouse_env.core import summary_of
from warehouse_env.env import make_config
from warehouse_env.vector_buffers import checked_nbytes_per_env, copied, copied_infos, new_buffers
from warehouse_env.vector_spaces import batched_action_space, batched_observation_space, robot_spaces


class VectorWarehouse:
    """``num_envs`` warehouses of one config, stepped in lockstep with numpy arrays.

    ``step(actions)`` is the parallel env's ``step``: int ``(num_envs, robots)``
    actions, one cycle in which every acting robot of every warehouse moves
    once in turn order; actions of robots that do not act are ignored (every
    entry must still be in 0..3, or 0..4 with the wait action). ``step_turn(actions)`` is the AEC env's
    ``step``: int ``(num_envs,)`` actions, one move per warehouse by the robot
    whose turn it is, which sees the moves made before it.

    Both return observations, rewards float64 ``(num_envs, robots)``,
    terminations and truncations bool ``(num_envs, robots)``, and ``infos``, a
    flat dict of arrays. With ``copy=True`` (the default, as in Gymnasium's
    ``SyncVectorEnv``) every returned array and the infos dict are new, and
    later calls leave them alone; with ``copy=False`` they are the
    simulator's preallocated buffers, overwritten by the next call (copy
    what you keep), which saves the copies' time. A robot's flag is True
    only in the call in which its episode ends (the call in whose dicts the
    parallel or AEC env last lists it); a robot that does not act gets
    reward 0 and False flags.

    ``infos`` (``(num_envs, robots)`` unless said): ``position`` and
    ``delivery_point`` int ``(..., 2)`` as ``(row, col)`` (the current one:
    lifelong tasks draw a new one at each delivery), ``moves``,
    ``collisions``, ``delivered``, ``deliveries``, ``return`` (the current episode's, as in the
    envs' infos), ``action_mask`` int8 ``(..., 4)`` with ``action_mask=True``,
    ``active`` (the robot was in the env's ``agents`` when the call began),
    ``episode_end`` ``(num_envs,)``, the ``final_*`` entries below and, from
    ``step_turn``, ``agent`` ``(num_envs,)``: whose turn it is now.

    Auto-reset: a warehouse whose robots have all ended resets within the same
    call (a new map with ``random_maps``): ``episode_end[k]`` is True, the
    returned observations and the live infos of warehouse k are those of its
    new episode, and the finished episode is in ``final_observation``
    (``(num_envs, robots, *observation_shape)``; ``final_action_mask`` too with
    ``mask_in_observation``) and in ``final_return``, ``final_moves``,
    ``final_collisions``, ``final_delivered``, ``final_deliveries`` and, per warehouse,
    ``final_success``, ``final_cycles``, ``final_makespan`` and
    ``final_sum_of_costs`` (-1 unless every robot delivered),
    ``final_throughput`` (deliveries per cycle), the numbers of the envs'
    ``episode_summary()``. The ``final_*`` rows are valid only where
    ``episode_end`` is True (with ``copy=True`` the others are zero).

    Seeding: warehouse k uses the generator that ``reset(seed=seed + k)``
    gives the envs, so with ``num_envs=1`` the simulator follows
    ``parallel_env().reset(seed=seed)`` exactly, and warehouse k follows a
    parallel env reset with ``seed + k`` and then reset without a seed after
    each episode. With no seed, a random base seed is drawn. Only
    ``random_maps`` and lifelong tasks consume randomness: lifelong delivery
    points come from a counter-based stream keyed once per seeded episode
    (:mod:`warehouse_env.draws`), which the kernel computes to the same bits
    as the envs.

    Backend: the rules run in numba's compiled kernels
    (:mod:`warehouse_env.batch.kernels`, numba being a dependency): each
    ``step`` or ``step_turn`` is one compiled call. ``backend`` may be None
    or ``"numba"``; the plain-numpy backend of 0.1.0 is retired.

    Gymnasium's vector-env conventions: ``num_envs``, ``metadata``,
    ``single_observation_space`` and ``single_action_space`` (one robot's, as
    the parallel env's), ``observation_space`` and ``action_space`` (the
    batch's, ``(num_envs, robots, ...)``, see :mod:`warehouse_env.vector_spaces`),
    ``close()`` and use as a context manager. It is not a
    ``gymnasium.vector.VectorEnv``: rewards and flags are per robot,
    ``(num_envs, robots)``, where Gymnasium's vector wrappers expect one per
    env. A batch whose arrays would need more than the machine's physical
    memory is refused with a ValueError before anything is allocated
    (:func:`~warehouse_env.vector_buffers.checked_nbytes_per_env`).
    """

    metadata = {"name": WarehouseAdapter.metadata["name"], "render_modes": []}
    """The envs' name; no render modes: the simulator does not render."""
    render_mode = None
    """Always None (``vector_env`` refuses a ``render_mode``)."""

    def __init__(self, config: WarehouseConfig | None, *, num_envs: int, seed: int | None,
                 backend: Literal["numba"] | None, copy: bool, fields: dict):
        config = make_config(config, None, fields)
        if config.render_mode is not None:
            raise ValueError("vector_env does not render: leave render_mode None (render one env() instead)")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if not isinstance(copy, bool):
            raise TypeError(f"copy must be True (return copies) or False (return the reused buffers), got {copy!r}")
        self._seed = _checked_seed(seed)
        self.config = config
        self.num_envs, self.num_robots = int(num_envs), config.n_robots
        self.copy = copy
        """Whether the arrays returned by ``reset``, ``step`` and ``step_turn`` are copies (see the class docstring)."""
        self.closed = False
        """Whether :meth:`close` was called."""
        if backend not in (None, "numba"):
            raise ValueError(f"backend must be None or 'numba' (the compiled kernels; the numpy backend was retired "
                             f"in 0.2.0), got {backend!r}")
        self._rules = batch.rules_of(config)
        self.backend = "numba"
        """Who runs the rules: always ``"numba"``, the compiled kernels."""
        mode_shape, mode_dtype = batch.observation_shape(self._rules)
        self.observation_shape = (int(np.prod(mode_shape)),) if config.flatten else mode_shape
        """One robot's observation array (``"observation"`` with ``mask_in_observation``)."""
        self.observation_dtype = np.dtype(np.float32 if config.flatten else mode_dtype)
        self.nbytes_per_env = checked_nbytes_per_env(self._rules, self.num_envs, self.observation_shape,
                                                     self.observation_dtype)
        """Bytes held per warehouse: the state's arrays and every preallocated output."""
        self._state = batch.new_state(self._rules, self.num_envs)
        self._buffers = new_buffers(self._rules, self._state, self.observation_shape, self.observation_dtype)
        self._rngs: list | None = None
        self._started = False
        self._all = np.arange(self.num_envs)
        from warehouse_env.batch.compiled import CompiledCalls  # numba's start-up: here, not at import

        out = self._buffers
        self._calls = CompiledCalls(self._rules, self._state, out.observations, out.turn_observations, out.rewards,
                                    out.terminations, out.truncations, out.infos)
        """The kernel calls (:class:`~warehouse_env.batch.compiled.CompiledCalls`), one per ``step``."""

    @functools.cached_property
    def _robot_spaces(self) -> tuple[spaces.Space, spaces.Discrete]:
        """One robot's observation and action spaces, made on first use (it builds a parallel env)."""
        return robot_spaces(self.config)

    @property
    def single_observation_space(self) -> spaces.Space:
        """One robot's observation space: ``parallel_env(config).observation_space(agent)``."""
        return self._robot_spaces[0]

    @property
    def single_action_space(self) -> spaces.Discrete:
        """One robot's action space: ``Discrete(4)`` (5 with the wait action), as ``parallel_env(config).action_space(agent)``."""
        return self._robot_spaces[1]

    @functools.cached_property
    def observation_space(self) -> spaces.Space:
        """What ``reset`` and ``step`` return: ``single_observation_space`` batched to ``(num_envs, robots, ...)``.

        Made on first use: its bounds are two arrays as big as the observations.
        """
        return batched_observation_space(self.single_observation_space, self.num_envs, self.num_robots)

    @functools.cached_property
    def action_space(self) -> spaces.MultiDiscrete:
        """What ``step`` takes: ``MultiDiscrete`` ``(num_envs, robots)`` of 4 actions."""
        return batched_action_space(self.single_action_space, self.num_envs, self.num_robots)

    @property
    def boards(self) -> Boards:
        """The warehouses' padded grids, robot cells and current delivery points, as :mod:`warehouse_env.batch.features` reads them.

        Views of the live state: they follow every ``reset``, ``step`` and
        ``step_turn`` (after auto-reset, the new episodes').
        """
        self._check_open("boards")
        return boards_of(self._rules, self._state)

    def close(self) -> None:
        """Let go of every array (the outputs already returned stay valid); closing again does nothing.

        Any later ``reset``, ``step``, ``step_turn``, ``episode_summary`` or ``boards`` raises a RuntimeError.
        """
        self.closed = True
        self._state = self._buffers = self._calls = None

    def __enter__(self) -> VectorWarehouse:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def reset(self, seed: int | None = None):
        """Start a new episode in every warehouse; return ``(observations, infos)``.

        ``seed`` reseeds warehouse k with ``seed + k``; without one, the first
        reset uses ``vector_env``'s seed and later ones go on with the
        warehouses' generators.
        """
        self._check_open("reset()")
        seed = _checked_seed(seed)
        if seed is None and self._rngs is None:
            seed = self._seed if self._seed is not None else int(np.random.SeedSequence().entropy)
        if seed is not None and (self.config.random_maps is not None or self.config.lifelong):
            self._rngs = [seeding.np_random(seed + k)[0] for k in range(self.num_envs)]
        elif seed is not None:
            self._rngs = []
        self._started = True
        out = self._buffers
        out.infos["episode_end"][:] = False
        out.infos["active"][:] = True
        self._calls.reset(self._all, self._rngs, seeded=seed is not None)
        return self._returned(out.observations, out.infos)

    def step(self, actions: np.ndarray):
        """One cycle in every warehouse (the parallel env's ``step``); see the class docstring."""
        actions = self._checked(actions, (self.num_envs, self.num_robots), "step")
        self._failed(self._calls.play(actions, False, self._rngs), actions, "step")
        out = self._buffers
        return self._returned(out.observations, out.rewards, out.terminations, out.truncations, out.infos)

    def step_turn(self, actions: np.ndarray):
        """One move per warehouse by the robot whose turn it is (the AEC env's ``step``).

        Returns ``(observations, rewards, terminations, truncations, infos)``:
        the observations ``(num_envs, *observation_shape)`` are those of the
        robot whose turn it is now, ``infos["agent"]`` (after any end of cycle
        and auto-reset), the rewards the move's, at the mover's entry. A cycle
        ends when its last acting robot has moved; the flags of the robots that
        end there are set, as in the AEC env's dicts before the None steps
        (which this simulator does not need).
        """
        actions = self._checked(actions, (self.num_envs,), "step_turn")
        self._failed(self._calls.play(actions, True, self._rngs), actions, "step_turn")
        out = self._buffers
        return self._returned(out.turn_observations, out.rewards, out.terminations, out.truncations, out.infos)

    def episode_summary(self, k: int) -> dict:
        """Warehouse ``k``'s current episode as the envs' ``episode_summary()`` gives it."""
        self._check_open("episode_summary()")
        if not self._started:
            raise RuntimeError("call reset() before episode_summary()")
        if not 0 <= k < self.num_envs:
            raise IndexError(f"warehouse {k} does not exist: num_envs is {self.num_envs}")
        s = self._state
        return summary_of(self.config.agents, s.returns[k].tolist(), s.moves[k].tolist(), s.collisions[k].tolist(),
                          s.done[k].tolist(), s.deliveries[k].tolist(), int(s.cycle[k]), s.delivered_cycle[k].tolist())

    def _checked(self, actions, shape: tuple[int, ...], method: str) -> np.ndarray:
        """``actions`` as an int array of ``shape``, or a clear error (nothing changed yet; the values: :meth:`_failed`)."""
        self._check_open(f"{method}()")
        if not self._started:
            raise RuntimeError(f"call reset() before {method}()")
        actions = np.asarray(actions)
        if not np.issubdtype(actions.dtype, np.integer):
            raise TypeError(f"{method} actions must be ints {actions_text(self.config.n_actions)}, got dtype {actions.dtype}")
        if actions.shape != shape:
            raise ValueError(f"{method} takes actions of shape {shape} (num_envs{', robots' if len(shape) == 2 else ''}), got {actions.shape}")
        return actions

    def _returned(self, *outputs) -> tuple:
        """``outputs`` (the infos last) as a call returns them: copies with ``copy=True``, else the buffers."""
        if not self.copy:
            return outputs
        *arrays, infos = outputs
        return (*map(copied, arrays), copied_infos(infos))

    def _check_open(self, what: str) -> None:
        """A RuntimeError naming ``what`` (the call or attribute used) after :meth:`close`."""
        if self.closed:
            raise RuntimeError(f"{what} on a closed vector_env: close() let go of its arrays; make a new one "
                               "with warehouse_env.vector_env(...)")

    def _failed(self, code: int, actions: np.ndarray, method: str) -> None:
        """Raise the error of a call refused with ``code`` (1: an action not in 0..3 or 0..4, 2: a cycle under way)."""
        if code == 1:
            n = self.config.n_actions
            bad = tuple(int(x) for x in np.argwhere((actions < 0) | (actions >= n))[0])
            raise ValueError(f"{method} actions must be in 0..{n - 1} (ignored entries too), got {actions[bad]} at index {bad}")
        if code:
            raise RuntimeError("a cycle is under way (step_turn was called): finish it with step_turn before step")


def _checked_seed(seed):
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be None or an int >= 0, got {seed!r}")
    return None if seed is None else int(seed)


def vector_env(config: WarehouseConfig | None = None, *, num_envs: int, seed: int | None = None,
               backend: Literal["numba"] | None = None, copy: bool = True, **fields) -> VectorWarehouse:
    """A batch simulator of ``num_envs`` warehouses (fields as for :func:`warehouse_env.env`); see :class:`VectorWarehouse`."""
    return VectorWarehouse(config, num_envs=num_envs, seed=seed, backend=backend, copy=copy, fields=fields)
