"""The rules of K warehouses at once: plain data and functions over a leading batch axis.

No PettingZoo, no torch: numpy arrays and functions that update them in place.
The rules are those of :class:`warehouse_env.core.Warehouse` (its move and
its cycle: turns, end-of-cycle flags, truncation, ``fixed_agents``), applied
to every warehouse of a batch: a second execution of the same rules, bound to
the first by ``tests/test_vector_env.py`` (``benchmarks/batch_k1.py``: at K = 1
a turn through the batch kernel costs about 20x the core's ``play_turn``):

* :class:`Rules` (frozen) holds what the config fixes: grid size, rewards,
  options. :class:`State` holds the arrays, each with a leading axis K: the
  maps (per warehouse, since ``random_maps`` draws one per episode) and the
  episode (positions, done, counters, cycle, whose turn it is).
* :func:`reset` starts new episodes in some warehouses, :func:`move` applies
  one robot's move in some warehouses, :func:`close_cycle` ends a cycle
  (end-of-cycle flags, truncation at ``max_cycles``, ``fixed_agents``),
  :func:`play_cycle` plays a whole cycle in turn order, :func:`play_turn`
  one robot's turn in every warehouse.
* The backend: ``"numpy"`` (these functions: plain numpy calls over the
  batch, always there) or ``"numba"`` (:mod:`~warehouse_env.batch.kernels`,
  one compiled loop over the warehouses, with the ``fast`` extra), chosen by
  :func:`rules_of`; both give identical results.
  :mod:`~warehouse_env.batch.backends` runs a call on the rules' backend.

Cells are indices into a flat grid padded by an obstacle border ``pad`` wide
(at least 1), so a move off the grid is blocked by one lookup: the padded cell
of ``(row, col)`` is ``(row + pad) * width + col + pad``.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.util import find_spec
from typing import Literal

import numpy as np

from warehouse_env.config import WarehouseConfig
from warehouse_env.core import DELTAS, EMPTY, OBSTACLE, ROBOT, WAIT, shortest_distances
from warehouse_env.draws import first_key, next_key, next_task
from warehouse_env.geometry import region_cells
from warehouse_env.layouts import random_map


@dataclass(frozen=True)
class Rules:
    """What a config fixes for every warehouse of a batch (all derived from a ``WarehouseConfig``)."""

    config: WarehouseConfig
    rows: int
    cols: int
    n_robots: int
    pad: int
    """Width of the obstacle border: ``view_radius`` for ``"local"``, else 1."""
    width: int
    """Padded columns, ``cols + 2 * pad``."""
    deltas: np.ndarray
    """intp ``(actions,)``: the flat padded offset of each action (0 for the wait action)."""
    rewards: np.ndarray
    """float64 ``(3,)``: reward of a blocked move, a move, a delivery (indexed by ``free + delivered``)."""
    backend: Literal["numba", "numpy"]
    """Who runs the cycles, turns, observations and masks: the numba kernels or plain numpy."""

    @property
    def padded_cells(self) -> int:
        """Cells of the padded grid."""
        return (self.rows + 2 * self.pad) * self.width


def rules_of(config: WarehouseConfig, backend: Literal["numba", "numpy"] | None = None) -> Rules:
    """The :class:`Rules` of ``config``; ``backend`` None picks ``"numba"`` where numba is installed."""
    if backend is None:
        backend = "numba" if find_spec("numba") is not None else "numpy"
    elif backend not in ("numba", "numpy"):
        raise ValueError(f"backend must be 'numba', 'numpy' or None (numba where installed), got {backend!r}")
    elif backend == "numba" and find_spec("numba") is None:
        raise ImportError("backend='numba' needs numba: pip install 'warehouse-env[fast]' (or backend='numpy')")
    pad = config.view_radius if config.observation == "local" else 1
    width = config.cols + 2 * pad
    return Rules(
        config=config, rows=config.rows, cols=config.cols, n_robots=config.n_robots, pad=pad, width=width,
        deltas=np.array([dr * width + dc for dr, dc in DELTAS] + [0] * config.wait_action, dtype=np.intp),
        rewards=np.array([config.reward_blocked, config.reward_move, config.reward_delivered]),
        backend=backend,
    )


@dataclass
class State:
    """The arrays of K warehouses (K = ``len(cycle)``); N robots each; cells are padded flat indices.

    Map (rewritten by :func:`reset` where ``random_maps`` draws maps):
    ``walls`` bool ``(K, cells)`` obstacles and border; ``spawns``,
    ``first_goals`` (the map's delivery points) intp ``(K, N)``;
    ``distances`` int32 ``(K, N, cells)`` shortest-path moves to each robot's
    goal (None unless ``reward_closer``); ``tasks`` intp ``(K, T)``, the
    lifelong task cells in increasing order, the first ``task_count[k]`` of
    row k valid (``(K, 0)`` for one-shot tasks).

    Lifelong stream: ``task_key`` uint64 ``(K,)``, ``draws`` int64 ``(K, N)``
    (each robot's next draw number, :mod:`warehouse_env.draws`).

    Episode: ``grid`` int8 ``(K, cells)`` EMPTY / ROBOT / OBSTACLE (robots on
    the grid; a removed robot is not); ``positions``, ``goals`` (the current
    delivery points) intp ``(K, N)``; ``deliveries`` int64 ``(K, N)``; ``done``
    bool (delivered); ``acting`` bool (in the env's ``agents``: its episode
    has not ended); ``moves``, ``collisions`` int64, ``returns`` float64,
    ``delivered_cycle`` int64 (cycle of delivery, 0 before), all ``(K, N)``;
    ``cycle``, ``turn`` (the robot to move next) int64 ``(K,)``; ``arrived``
    bool ``(K,)`` (a robot delivered in the current cycle).
    """

    walls: np.ndarray
    spawns: np.ndarray
    first_goals: np.ndarray
    distances: np.ndarray | None
    tasks: np.ndarray
    task_count: np.ndarray
    task_key: np.ndarray
    draws: np.ndarray
    goals: np.ndarray
    deliveries: np.ndarray
    grid: np.ndarray
    positions: np.ndarray
    done: np.ndarray
    acting: np.ndarray
    moves: np.ndarray
    collisions: np.ndarray
    returns: np.ndarray
    delivered_cycle: np.ndarray
    cycle: np.ndarray
    turn: np.ndarray
    arrived: np.ndarray


def new_state(rules: Rules, num_envs: int) -> State:
    """A state of ``num_envs`` warehouses on the config's map, before any :func:`reset`."""
    state = empty_state(rules, num_envs)
    config = rules.config
    _load_map(rules, state, np.arange(num_envs), config.obstacle_mask(), config.spawns, config.goals)
    return state


def empty_state(rules: Rules, num_envs: int) -> State:
    """The arrays of a :class:`State` of ``num_envs`` warehouses with no map loaded yet (:func:`new_state` loads it)."""
    k, n, cells = num_envs, rules.n_robots, rules.padded_cells
    config = rules.config
    tasks = 0 if not config.lifelong else len(config.task_cells) if config.task_cells is not None \
        else config.rows * config.cols
    return State(
        walls=np.empty((k, cells), dtype=bool), spawns=np.empty((k, n), dtype=np.intp),
        first_goals=np.empty((k, n), dtype=np.intp),
        distances=np.empty((k, n, cells), dtype=np.int32) if rules.config.reward_closer else None,
        tasks=np.zeros((k, tasks), dtype=np.intp), task_count=np.zeros(k, dtype=np.int64),
        task_key=np.zeros(k, dtype=np.uint64), draws=np.zeros((k, n), dtype=np.int64),
        goals=np.empty((k, n), dtype=np.intp), deliveries=np.zeros((k, n), dtype=np.int64),
        grid=np.empty((k, cells), dtype=np.int8), positions=np.empty((k, n), dtype=np.intp),
        done=np.zeros((k, n), dtype=bool), acting=np.zeros((k, n), dtype=bool),
        moves=np.zeros((k, n), dtype=np.int64), collisions=np.zeros((k, n), dtype=np.int64),
        returns=np.zeros((k, n)), delivered_cycle=np.zeros((k, n), dtype=np.int64),
        cycle=np.zeros(k, dtype=np.int64), turn=np.zeros(k, dtype=np.int64), arrived=np.zeros(k, dtype=bool),
    )


def padded_cell(rules: Rules, row, col):
    """The padded flat index of ``(row, col)`` (ints or arrays)."""
    return (np.asarray(row) + rules.pad) * rules.width + np.asarray(col) + rules.pad


def row_col(rules: Rules, cells: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """int ``(*cells.shape, 2)``: the ``(row, col)`` of padded flat indices (written into ``out`` if given)."""
    out = np.empty((*cells.shape, 2), dtype=np.intp) if out is None else out
    np.divmod(cells, rules.width, out=(out[..., 0], out[..., 1]))
    out -= rules.pad
    return out


def _load_map(rules: Rules, state: State, ks: np.ndarray, obstacles: np.ndarray, spawns, goals) -> None:
    """Write one map (bool ``(rows, cols)`` obstacles, spawns, goals) into warehouses ``ks``."""
    p = rules.pad
    walls = np.ones((rules.rows + 2 * p, rules.width), dtype=bool)
    walls[p : p + rules.rows, p : p + rules.cols] = obstacles
    state.walls[ks] = walls.ravel()
    state.spawns[ks] = [padded_cell(rules, r, c) for r, c in spawns]
    state.first_goals[ks] = [padded_cell(rules, r, c) for r, c in goals]
    if rules.config.lifelong:
        cells = rules.config.task_cells if rules.config.task_cells is not None else region_cells(obstacles, spawns[0])
        tasks = np.sort(padded_cell(rules, *np.array(cells, dtype=np.intp).reshape(-1, 2).T))
        state.tasks[ks, : tasks.size] = tasks
        state.task_count[ks] = tasks.size
    if state.distances is not None:
        for i, goal in enumerate(goals):
            dist = np.full(walls.shape, -1, dtype=np.int32)
            dist[p : p + rules.rows, p : p + rules.cols] = shortest_distances(obstacles, goal)
            state.distances[ks, i] = dist.ravel()


def reset(rules: Rules, state: State, ks: np.ndarray, rngs: list | None, seeded: bool = False) -> None:
    """Start a new episode in warehouses ``ks``: every robot on its spawn, counters zeroed.

    With ``random_maps``, warehouse k first draws a new map from ``rngs[k]``
    exactly as the envs do (:func:`warehouse_env.layouts.random_map` on the
    env's generator), so the draws match a parallel env using that generator.
    With lifelong tasks the episode's task key is drawn from ``rngs[k]`` where
    ``seeded`` (the generators were just seeded), else it follows from the
    last one, as the envs do.
    """
    config = rules.config
    if config.random_maps is not None:
        for k in ks.tolist():
            drawn = random_map(config.rows, config.cols, config.n_robots, config.random_maps, rngs[k])
            obstacles = np.zeros((config.rows, config.cols), dtype=bool)
            obstacles[tuple(np.array(drawn.obstacles, dtype=np.intp).reshape(-1, 2).T)] = True
            _load_map(rules, state, np.array([k]), obstacles, drawn.spawns, drawn.goals)
    grid = np.where(state.walls[ks], OBSTACLE, EMPTY).astype(np.int8)
    spawns = state.spawns[ks]
    np.put_along_axis(grid, spawns, ROBOT, axis=1)
    state.grid[ks] = grid
    state.positions[ks] = spawns
    state.goals[ks] = state.first_goals[ks]
    state.acting[ks] = True
    if config.lifelong:
        state.task_key[ks] = [first_key(rngs[k]) if seeded else next_key(int(state.task_key[k])) for k in ks.tolist()]
    for counter in (state.done, state.moves, state.collisions, state.returns, state.delivered_cycle,
                    state.cycle, state.turn, state.arrived, state.deliveries, state.draws):
        counter[ks] = 0


def move(rules: Rules, state: State, ks: np.ndarray, robots: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Robot ``robots[j]`` of warehouse ``ks[j]`` takes ``actions[j]``; return the float64 rewards.

    The core's move, batched: a move off the grid or into an obstacle or a
    robot is blocked (the robot stays, a collision is counted, reward
    ``reward_blocked``); the wait action stays put, never blocked; a move
    onto the robot's goal delivers (done; the robot stays on the cell unless
    ``finished="remove"``; with lifelong tasks, not done: it draws its next
    goal); the shaping term ``reward_closer * (d_before - d_after)`` is added
    to unblocked moves.
    ``ks`` must not repeat; the robots must be acting and not done (so on the
    grid); the caller checks the actions.
    """
    n, cells = state.positions.shape[1], state.grid.shape[1]
    robot = ks * n + robots
    positions, grid = state.positions.reshape(-1), state.grid.reshape(-1)
    here = positions[robot]
    there = here + rules.deltas[actions]
    base = ks * cells
    free = grid[base + there] == EMPTY
    if rules.config.wait_action:
        waiting = actions == WAIT
        free |= waiting
        delivered = free & ~waiting & (there == state.goals.reshape(-1)[robot])
    else:
        delivered = free & (there == state.goals.reshape(-1)[robot])
    rewards = rules.rewards[free.view(np.int8) + delivered]
    target = np.where(free, there, here)
    grid[base + here] = EMPTY
    grid[base + target] = np.where(delivered, EMPTY, ROBOT) if rules.config.finished == "remove" else ROBOT
    positions[robot] = target
    if state.distances is not None:
        dist = state.distances.reshape(-1)
        rewards += np.where(free, rules.config.reward_closer * (dist[robot * cells + here] - dist[robot * cells + target]), 0.0)
    state.moves.reshape(-1)[robot] += 1
    state.collisions.reshape(-1)[robot] += ~free
    state.deliveries.reshape(-1)[robot] += delivered
    state.returns.reshape(-1)[robot] += rewards
    if rules.config.lifelong:
        _next_tasks(state, ks[delivered], robots[delivered])
        return rewards
    state.done.reshape(-1)[robot] = delivered
    state.delivered_cycle.reshape(-1)[robot] = delivered * (state.cycle[ks] + 1)
    state.arrived[ks] |= delivered
    return rewards


def _next_tasks(state: State, ks: np.ndarray, robots: np.ndarray) -> None:
    """Robot ``robots[j]`` of warehouse ``ks[j]`` delivered: its next goal (:func:`warehouse_env.draws.next_task`)."""
    for k, i in zip(ks.tolist(), robots.tolist()):
        tasks = state.tasks[k, : state.task_count[k]].tolist()
        state.goals[k, i], state.draws[k, i] = next_task(int(state.task_key[k]), i, int(state.draws[k, i]), tasks,
                                                         state.goals[k].tolist())


def play_cycle(rules: Rules, state: State, actions: np.ndarray, rewards: np.ndarray, terminations: np.ndarray,
               truncations: np.ndarray) -> np.ndarray:
    """One whole cycle in every warehouse: each acting robot moves once, in turn order; then :func:`close_cycle`.

    ``actions`` int ``(K, N)`` (entries of robots that do not move are
    ignored); each move's reward is written into ``rewards`` float64
    ``(K, N)``, 0 for robots that do not move (not acting, or done and kept
    with ``fixed_agents``), and the flags of the robots whose episode ends
    into ``terminations`` and ``truncations`` bool ``(K, N)``. Returns the
    warehouses whose episode is over (no robot acting).
    """
    rewards[:] = 0.0
    for i in range(rules.n_robots):
        ks = np.flatnonzero(state.acting[:, i] & ~state.done[:, i])
        if ks.size:
            rewards[ks, i] = move(rules, state, ks, np.full(ks.size, i), actions[ks, i])
    return close_cycle(rules, state, np.arange(state.cycle.size), terminations, truncations)


def play_turn(rules: Rules, state: State, actions: np.ndarray, rewards: np.ndarray, terminations: np.ndarray,
              truncations: np.ndarray) -> np.ndarray:
    """One turn in every warehouse: robot ``turn[k]`` takes ``actions[k]`` (unless done), the turn passes on.

    The move's reward is written at the mover's entry of ``rewards`` float64
    ``(K, N)`` (0 elsewhere). Where that robot was the last acting one the
    cycle closes (:func:`close_cycle`: the flags, False elsewhere). Returns
    the warehouses whose episode is over, as :func:`play_cycle`.
    """
    rewards[:] = 0.0
    terminations[:] = False
    truncations[:] = False
    robots = state.turn.copy()
    ks = np.flatnonzero(~state.done[np.arange(robots.size), robots])
    rewards[ks, robots[ks]] = move(rules, state, ks, robots[ks], actions[ks])
    later = state.acting & (np.arange(rules.n_robots) > robots[:, None])  # acting robots after the mover
    found = later.any(axis=1)
    state.turn[found] = later.argmax(axis=1)[found]
    return close_cycle(rules, state, np.flatnonzero(~found), terminations, truncations)


def close_cycle(rules: Rules, state: State, ks: np.ndarray, terminations: np.ndarray,
                truncations: np.ndarray) -> np.ndarray:
    """End the current cycle in warehouses ``ks``; return those of them whose episode is over (none acting).

    The cycle count goes up; a robot that delivered during the cycle ends now
    (with ``fixed_agents``, robots end only together, when all have
    delivered); after ``max_cycles`` cycles every acting robot ends. An
    ending robot is terminated if done, else truncated (rows ``ks`` of the
    bool ``(K, N)`` flags); it stops acting. The first acting robot has the
    next turn (robot 0 where none is left).
    """
    state.cycle[ks] += 1
    truncate = (state.cycle[ks] >= rules.config.max_cycles)[:, None]
    acting, done = state.acting[ks], state.done[ks]
    if rules.config.fixed_agents:
        ending = acting & (truncate | done.all(axis=1, keepdims=True))
    else:
        ending = acting & (truncate | done)
    acting &= ~ending
    state.acting[ks] = acting
    state.arrived[ks] = False
    terminations[ks] = ending & done
    truncations[ks] = ending & ~done
    state.turn[ks] = acting.argmax(axis=1)
    return ks[~acting.any(axis=1)]
