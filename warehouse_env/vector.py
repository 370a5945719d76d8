"""The batch simulator: K warehouses stepped together, a cycle or a turn per call.

:func:`vector_env` is the public entry point; :class:`VectorWarehouse` drives
the batch core (:mod:`warehouse_env.batch`), so its rules are the envs'.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from gymnasium.utils import seeding

from warehouse_env import batch
from warehouse_env.batch.features import Boards, boards_of
from warehouse_env.batch.numpy_calls import FINAL_ROBOT, NumpyCalls
from warehouse_env.config import WarehouseConfig
from warehouse_env.core import N_ACTIONS
from warehouse_env.env import make_config

_FINAL_ENV = ("success", "cycles", "makespan", "sum_of_costs")


class VectorWarehouse:
    """``num_envs`` warehouses of one config, stepped in lockstep with numpy arrays.

    ``step(actions)`` is the parallel env's ``step``: int ``(num_envs, robots)``
    actions, one cycle in which every acting robot of every warehouse moves
    once in turn order; actions of robots that do not act are ignored (every
    entry must still be in 0..3). ``step_turn(actions)`` is the AEC env's
    ``step``: int ``(num_envs,)`` actions, one move per warehouse by the robot
    whose turn it is, which sees the moves made before it.

    Both return preallocated arrays, overwritten by the next call (copy what
    you keep): observations, rewards float64 ``(num_envs, robots)``,
    terminations and truncations bool ``(num_envs, robots)``, and ``infos``, a
    flat dict of arrays. A robot's flag is True only in the call in which its
    episode ends (the call in whose dicts the parallel or AEC env last lists
    it); a robot that does not act gets reward 0 and False flags.

    ``infos`` (``(num_envs, robots)`` unless said): ``position`` and
    ``delivery_point`` int ``(..., 2)`` as ``(row, col)``, ``moves``,
    ``collisions``, ``delivered``, ``return`` (the current episode's, as in the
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
    ``final_collisions``, ``final_delivered`` and, per warehouse,
    ``final_success``, ``final_cycles``, ``final_makespan`` and
    ``final_sum_of_costs`` (-1 unless every robot delivered), the numbers of
    the envs' ``episode_summary()``. The ``final_*`` rows are valid only where
    ``episode_end`` is True.

    Seeding: warehouse k uses the generator that ``reset(seed=seed + k)``
    gives the envs, so with ``num_envs=1`` the simulator follows
    ``parallel_env().reset(seed=seed)`` exactly, and warehouse k follows a
    parallel env reset with ``seed + k`` and then reset without a seed after
    each episode. With no seed, a random base seed is drawn. Only
    ``random_maps`` consumes randomness.

    Backend: ``"numba"`` runs cycles, turns, observations and masks in
    compiled kernels (numba installed: the ``fast`` extra), ``"numpy"`` in
    plain numpy; None (the default) picks numba where it is installed. Both
    give identical results.
    """

    def __init__(self, config: WarehouseConfig | None, *, num_envs: int, seed: int | None,
                 backend: Literal["numba", "numpy"] | None, fields: dict):
        config = make_config(config, None, fields)
        if config.render_mode is not None:
            raise ValueError("vector_env does not render: leave render_mode None (render one env() instead)")
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        self._seed = _checked_seed(seed)
        self.config = config
        self.num_envs, self.num_robots = int(num_envs), config.n_robots
        self._rules = batch.rules_of(config, backend)
        self.backend = self._rules.backend
        """``"numba"`` or ``"numpy"``: who runs the hot paths."""
        self._state = batch.new_state(self._rules, self.num_envs)
        mode_shape, mode_dtype = batch.observation_shape(self._rules)
        self.observation_shape = (int(np.prod(mode_shape)),) if config.flatten else mode_shape
        """One robot's observation array (``"observation"`` with ``mask_in_observation``)."""
        self.observation_dtype = np.dtype(np.float32 if config.flatten else mode_dtype)
        self._rngs: list | None = None
        self._started = False
        k, n = self.num_envs, self.num_robots
        self._all = np.arange(k)
        self._obs = self._new_observations((k, n))
        self._turn_obs = self._new_observations((k,))
        self._rewards = np.zeros((k, n))
        self._terminations = np.zeros((k, n), dtype=bool)
        self._truncations = np.zeros((k, n), dtype=bool)
        self._infos = {
            "position": np.zeros((k, n, 2), dtype=np.intp), "delivery_point": np.zeros((k, n, 2), dtype=np.intp),
            "moves": self._state.moves, "collisions": self._state.collisions, "delivered": self._state.done,
            "return": self._state.returns, "active": np.zeros((k, n), dtype=bool),
            "episode_end": np.zeros(k, dtype=bool), "agent": self._state.turn,
        }
        if config.action_mask:
            self._infos["action_mask"] = np.zeros((k, n, N_ACTIONS), dtype=np.int8)
        final = self._new_observations((k, n))
        if config.mask_in_observation:
            self._infos["final_observation"], self._infos["final_action_mask"] = final.values()
        else:
            self._infos["final_observation"] = final
        for name, like in zip(FINAL_ROBOT, (self._state.returns, self._state.moves, self._state.collisions, self._state.done)):
            self._infos[f"final_{name}"] = np.zeros_like(like)
        for name in _FINAL_ENV:
            self._infos[f"final_{name}"] = np.zeros(k, dtype=bool if name == "success" else np.int64)
        if self.backend == "numba":
            from warehouse_env.batch.compiled import CompiledCalls as Calls
        else:
            Calls = NumpyCalls
        self._calls = Calls(self._rules, self._state, self._obs, self._turn_obs, self._rewards, self._terminations,
                            self._truncations, self._infos)
        """The backend's calls: :class:`~warehouse_env.batch.compiled.CompiledCalls` (one kernel call each) or
        :class:`~warehouse_env.batch.numpy_calls.NumpyCalls`."""

    def _new_observations(self, lead: tuple[int, ...]):
        obs = np.zeros(lead + self.observation_shape, dtype=self.observation_dtype)
        if self.config.mask_in_observation:
            return {"observation": obs, "action_mask": np.zeros(lead + (N_ACTIONS,), dtype=np.int8)}
        return obs

    @property
    def boards(self) -> Boards:
        """The warehouses' padded grids, robot cells and delivery points, as :mod:`warehouse_env.batch.features` reads them.

        Views of the live state: they follow every ``reset``, ``step`` and
        ``step_turn`` (after auto-reset, the new episodes').
        """
        return boards_of(self._rules, self._state)

    @property
    def nbytes_per_env(self) -> int:
        """Bytes held per warehouse: the state's arrays and every preallocated output."""
        arrays = list(vars(self._state).values()) + [self._rewards, self._terminations, self._truncations]
        for item in (self._obs, self._turn_obs, *self._infos.values()):
            arrays += list(item.values()) if isinstance(item, dict) else [item]
        return sum(a.nbytes for a in {id(a): a for a in arrays if a is not None}.values()) // self.num_envs

    def reset(self, seed: int | None = None):
        """Start a new episode in every warehouse; return ``(observations, infos)``.

        ``seed`` reseeds warehouse k with ``seed + k``; without one, the first
        reset uses ``vector_env``'s seed and later ones go on with the
        warehouses' generators.
        """
        seed = _checked_seed(seed)
        if seed is None and self._rngs is None:
            seed = self._seed if self._seed is not None else int(np.random.SeedSequence().entropy)
        if seed is not None and self.config.random_maps is not None:
            self._rngs = [seeding.np_random(seed + k)[0] for k in range(self.num_envs)]
        elif seed is not None:
            self._rngs = []
        batch.reset(self._rules, self._state, self._all, self._rngs)
        self._started = True
        self._infos["episode_end"][:] = False
        self._infos["active"][:] = True
        self._calls.refresh(self._all)
        return self._obs, self._infos

    def step(self, actions: np.ndarray):
        """One cycle in every warehouse (the parallel env's ``step``); see the class docstring."""
        actions = self._checked(actions, (self.num_envs, self.num_robots), "step")
        self._failed(self._calls.play(actions, False, self._rngs), actions, "step")
        return self._obs, self._rewards, self._terminations, self._truncations, self._infos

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
        return self._turn_obs, self._rewards, self._terminations, self._truncations, self._infos

    def episode_summary(self, k: int) -> dict:
        """Warehouse ``k``'s current episode as the envs' ``episode_summary()`` gives it."""
        if not self._started:
            raise RuntimeError("call reset() before episode_summary()")
        if not 0 <= k < self.num_envs:
            raise IndexError(f"warehouse {k} does not exist: num_envs is {self.num_envs}")
        s = self._state
        agents = self.config.agents
        success = bool(s.done[k].all())
        return {
            "returns": dict(zip(agents, s.returns[k].tolist())), "moves": dict(zip(agents, s.moves[k].tolist())),
            "collisions": dict(zip(agents, s.collisions[k].tolist())),
            "delivered": dict(zip(agents, s.done[k].tolist())), "success": success, "cycles": int(s.cycle[k]),
            "makespan": int(s.delivered_cycle[k].max()) if success else None,
            "sum_of_costs": int(s.moves[k].sum()) if success else None,
        }

    def _checked(self, actions, shape: tuple[int, ...], method: str) -> np.ndarray:
        """``actions`` as an int array of ``shape``, or a clear error (nothing changed yet; the values: :meth:`_failed`)."""
        if not self._started:
            raise RuntimeError(f"call reset() before {method}()")
        actions = np.asarray(actions)
        if not np.issubdtype(actions.dtype, np.integer):
            raise TypeError(f"{method} actions must be ints 0..3 (0 right, 1 left, 2 up, 3 down), got dtype {actions.dtype}")
        if actions.shape != shape:
            raise ValueError(f"{method} takes actions of shape {shape} (num_envs{', robots' if len(shape) == 2 else ''}), got {actions.shape}")
        return actions

    @staticmethod
    def _failed(code: int, actions: np.ndarray, method: str) -> None:
        """Raise the error of a call refused with ``code`` (1: an action not in 0..3, 2: a cycle under way)."""
        if code == 1:
            bad = tuple(int(x) for x in np.argwhere((actions < 0) | (actions >= N_ACTIONS))[0])
            raise ValueError(f"{method} actions must be in 0..3 (ignored entries too), got {actions[bad]} at index {bad}")
        if code:
            raise RuntimeError("a cycle is under way (step_turn was called): finish it with step_turn before step")


def _checked_seed(seed):
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be None or an int >= 0, got {seed!r}")
    return None if seed is None else int(seed)


def vector_env(config: WarehouseConfig | None = None, *, num_envs: int, seed: int | None = None,
               backend: Literal["numba", "numpy"] | None = None, **fields) -> VectorWarehouse:
    """A batch simulator of ``num_envs`` warehouses (fields as for :func:`warehouse_env.env`); see :class:`VectorWarehouse`."""
    return VectorWarehouse(config, num_envs=num_envs, seed=seed, backend=backend, fields=fields)
