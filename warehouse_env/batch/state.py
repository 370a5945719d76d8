"""The state of K warehouses at once, and what a config fixes for all of them: plain numpy arrays.

No rules here: :mod:`~warehouse_env.batch.kernels` plays the moves, cycles,
resets, observations and summaries over this state, compiled with numba,
and :class:`~warehouse_env.batch.compiled.CompiledCalls` calls them. This
module builds the arrays and loads maps into them (the config's, or the
random maps drawn by :func:`start_episodes` from the envs' generators).

* :class:`Rules` (frozen) holds what the config fixes: grid size, rewards,
  options. :class:`State` holds the arrays, each with a leading axis K: the
  maps (per warehouse, since ``random_maps`` draws one per episode), the
  lifelong task cells and stream, and the episode (positions, delivery
  points, done, counters, cycle, whose turn it is).

The same state as :class:`warehouse_env.core.Warehouse`'s, batched: goals
and delivery counters are episode state, the random stream of lifelong
delivery points is the key and draw numbers of :mod:`warehouse_env.draws`,
rewards are indexed by the core's outcome codes (MOVED, BLOCKED, DELIVERED).
Cells are indices into a flat grid padded by an obstacle border ``pad`` wide
(at least 1), so a move off the grid is blocked by one lookup: the padded cell
of ``(row, col)`` is ``(row + pad) * width + col + pad`` (the core keeps
``(row, col)`` pairs; :func:`padded_cell` converts them, and the kernels' table of coordinates back).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from warehouse_env.config import WarehouseConfig
from warehouse_env.core import BLOCKED, DELIVERED, DELTAS, MOVED, shortest_distances
from warehouse_env.draws import first_key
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
    """float64 ``(3,)``: the reward of each outcome, indexed as the core's ``Layout.rewards`` (MOVED, BLOCKED,
    DELIVERED)."""

    @property
    def padded_cells(self) -> int:
        """Cells of the padded grid."""
        return (self.rows + 2 * self.pad) * self.width


def rules_of(config: WarehouseConfig) -> Rules:
    """The :class:`Rules` of ``config``."""
    pad = config.view_radius if config.observation == "local" else 1
    width = config.cols + 2 * pad
    rewards = np.empty(3)
    rewards[[MOVED, BLOCKED, DELIVERED]] = config.reward_move, config.reward_blocked, config.reward_delivered
    return Rules(
        config=config, rows=config.rows, cols=config.cols, n_robots=config.n_robots, pad=pad, width=width,
        deltas=np.array([dr * width + dc for dr, dc in DELTAS] + [0] * config.wait_action, dtype=np.intp),
        rewards=rewards,
    )


def observation_shape(rules: Rules) -> tuple[tuple[int, ...], type]:
    """``(shape, dtype)`` of one robot's observation in the config's mode, before ``flatten``."""
    config = rules.config
    if config.observation == "paper":
        return (rules.rows, rules.cols), np.int8
    if config.observation == "channels":
        return (4, rules.rows, rules.cols), np.float32
    side = 2 * config.view_radius + 1
    return (3, side, side), np.float32


class State(NamedTuple):
    """The arrays of K warehouses (K = ``len(cycle)``); N robots each; cells are padded flat indices.

    A NamedTuple, so that the kernels take it whole (numba passes it as one
    struct): its arrays change in place, never by assignment.

    Map (rewritten by :func:`start_episodes` where ``random_maps`` draws maps):
    ``walls`` bool ``(K, cells)`` obstacles and border; ``spawns``,
    ``first_goals`` (the map's delivery points) intp ``(K, N)``;
    ``distances`` int32 ``(K, N, cells)`` shortest-path moves to each robot's
    goal (``(0, 0, 0)`` unless ``reward_closer``); ``tasks`` intp ``(K, T)``, the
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
    distances: np.ndarray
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
        distances=np.empty((k, n, cells) if rules.config.reward_closer else (0, 0, 0), dtype=np.int32),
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
    if state.distances.size:
        for i, goal in enumerate(goals):
            dist = np.full(walls.shape, -1, dtype=np.int32)
            dist[p : p + rules.rows, p : p + rules.cols] = shortest_distances(obstacles, goal)
            state.distances[ks, i] = dist.ravel()


def start_episodes(rules: Rules, state: State, ks: np.ndarray, rngs: list | None, seeded: bool) -> None:
    """What starting new episodes in warehouses ``ks`` draws, before the kernel resets them.

    With ``random_maps``, warehouse k draws a new map from ``rngs[k]``
    exactly as the envs do (:func:`warehouse_env.layouts.random_map` on the
    env's generator), so the draws match a parallel env using that generator.
    With lifelong tasks and ``seeded`` (the generators were just seeded), the
    episode's task key comes next from ``rngs[k]``, as the envs draw it
    (unseeded, the kernel's reset derives it from the last key).
    """
    config = rules.config
    if config.random_maps is not None:
        for k in ks.tolist():
            drawn = random_map(config.rows, config.cols, config.n_robots, config.random_maps, rngs[k])
            obstacles = np.zeros((config.rows, config.cols), dtype=bool)
            obstacles[tuple(np.array(drawn.obstacles, dtype=np.intp).reshape(-1, 2).T)] = True
            _load_map(rules, state, np.array([k]), obstacles, drawn.spawns, drawn.goals)
    if config.lifelong and seeded:
        state.task_key[ks] = [first_key(rngs[k]) for k in ks.tolist()]
