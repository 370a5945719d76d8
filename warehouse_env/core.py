"""The rules of the warehouse world: numpy state and one move function.

This module knows nothing of PettingZoo. The AEC env, its parallel form, the
planner and any batch simulator drive the same :class:`Warehouse`, so the rules
of the world exist once, here.

Coordinates are ``(row, col)``, row 0 at the top, col 0 at the left.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

import numpy as np

Cell = tuple[int, int]

RIGHT, LEFT, UP, DOWN = 0, 1, 2, 3
ACTION_NAMES = ("right", "left", "up", "down")
DELTAS: tuple[Cell, ...] = ((0, 1), (0, -1), (-1, 0), (1, 0))
N_ACTIONS = 4

# Cell codes of the report's observation matrix.
EMPTY, SELF, ROBOT, OBSTACLE = 0, 1, 2, 3

# Outcomes of one move (the report's Table I).
MOVED, BLOCKED, DELIVERED = 0, 1, 2

_FREE, _WALL = -1, -2


def _flood(blocked: list, rows: int, cols: int, flat: list, start: Cell, value) -> None:
    """Breadth-first search from ``start`` over the free cells of ``blocked`` (rows of bools).

    ``flat`` holds one value per cell, -1 where unvisited; ``start`` must be set
    already. Each newly reached cell gets ``value(v)``, ``v`` the value of the
    cell it is reached from.
    """
    queue = deque([start])
    while queue:
        r, c = queue.popleft()
        v = value(flat[r * cols + c])
        for dr, dc in DELTAS:
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and not blocked[nr][nc]:
                k = nr * cols + nc
                if flat[k] < 0:
                    flat[k] = v
                    queue.append((nr, nc))


def shortest_distances(obstacles: np.ndarray, source: Cell) -> np.ndarray:
    """Moves needed from every cell to ``source`` around static obstacles.

    Returns an int32 array shaped like ``obstacles``; -1 marks cells that cannot
    reach ``source``. Robots are ignored: this is the single-robot distance.
    """
    rows, cols = obstacles.shape
    flat = [-1] * (rows * cols)
    r0, c0 = source
    flat[r0 * cols + c0] = 0
    _flood(obstacles.tolist(), rows, cols, flat, (r0, c0), lambda d: d + 1)
    return np.asarray(flat, dtype=np.int32).reshape(rows, cols)


def connected_components(obstacles: np.ndarray) -> np.ndarray:
    """Label of the 4-connected free region of every cell (-1 on obstacles)."""
    rows, cols = obstacles.shape
    blocked = obstacles.tolist()
    label = [-1] * (rows * cols)
    current = 0
    for start in range(rows * cols):
        r0, c0 = divmod(start, cols)
        if blocked[r0][c0] or label[start] >= 0:
            continue
        label[start] = current
        _flood(blocked, rows, cols, label, (r0, c0), lambda v: v)
        current += 1
    return np.asarray(label, dtype=np.int32).reshape(rows, cols)


def open_moves(obstacles: np.ndarray) -> np.ndarray:
    """int8 ``(rows, cols, 4)``: 1 where the action's move stays on the grid and off the obstacles.

    These are the moves the map alone does not block (robots are not counted:
    they move). The same test as :meth:`Warehouse.move` makes, without robots.
    """
    rows, cols = obstacles.shape
    free = np.zeros((rows + 2, cols + 2), dtype=bool)
    free[1:-1, 1:-1] = ~np.asarray(obstacles, dtype=bool)
    moves = np.empty((rows, cols, N_ACTIONS), dtype=np.int8)
    for a, (dr, dc) in enumerate(DELTAS):
        moves[:, :, a] = free[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
    return moves


class Warehouse:
    """State of one episode and the rules that change it.

    Robots move one at a time through :meth:`move`; the caller decides the turn
    order. A move that would leave the grid or enter an obstacle or another
    robot's cell is blocked: the robot stays and a collision is counted. A robot
    that enters its delivery point is done; it stays parked there (blocking the
    cell) unless ``remove_finished`` is set, in which case it leaves the grid.

    Arguments:
        obstacles: bool array ``(rows, cols)``, True where a shelf stands.
        spawns, goals: one ``(row, col)`` per robot, in turn order.
        rewards: ``(moved, blocked, delivered)`` rewards of one move.
        reward_closer: coefficient of the optional shaping term
            ``reward_closer * (d_before - d_after)``, d the shortest-path
            distance to the robot's delivery point (0 turns shaping off).
        remove_finished: finished robots leave the grid instead of parking.
        pad: width of the obstacle border kept around :attr:`grid` in
            :attr:`padded` (for local views); 0 for none.

    Attributes read by observers (never write them):
        grid: int8 ``(rows, cols)`` with EMPTY, ROBOT and OBSTACLE codes.
        padded: ``grid`` inside a border of OBSTACLE cells ``pad`` wide.
        positions: list of ``(row, col)`` per robot.
        done: list of bool per robot (reached its delivery point).
        moves, collisions, returns: per-robot counters of the episode.
    """

    def __init__(
        self,
        obstacles: np.ndarray,
        spawns: Sequence[Cell],
        goals: Sequence[Cell],
        *,
        rewards: tuple[float, float, float] = (-0.1, -2.0, 10.0),
        reward_closer: float = 0.0,
        remove_finished: bool = False,
        pad: int = 0,
    ):
        self.rows, self.cols = obstacles.shape
        self.n_robots = len(spawns)
        self.rewards = tuple(float(r) for r in rewards)
        self.reward_closer = float(reward_closer)
        self.remove_finished = bool(remove_finished)
        self.pad = int(pad)
        self.padded = np.full(
            (self.rows + 2 * self.pad, self.cols + 2 * self.pad), OBSTACLE, dtype=np.int8
        )
        self.grid = self._grid_view()
        self.set_map(obstacles, spawns, goals)

    def _grid_view(self) -> np.ndarray:
        """``grid`` as a view into ``padded``, so that one write updates both."""
        return self.padded[self.pad : self.pad + self.rows, self.pad : self.pad + self.cols]

    def __getstate__(self) -> dict:
        """Pickle and deepcopy state; ``grid`` is left out (copying would cut it loose from ``padded``)."""
        state = self.__dict__.copy()
        del state["grid"]
        return state

    def __setstate__(self, state: dict) -> None:
        """Restore a pickled or copied world, with ``grid`` a view into ``padded`` again."""
        self.__dict__.update(state)
        self.grid = self._grid_view()

    def set_map(self, obstacles: np.ndarray, spawns: Sequence[Cell], goals: Sequence[Cell]):
        """Replace the map (same size and robot count); takes effect at :meth:`reset`."""
        if obstacles.shape != (self.rows, self.cols) or len(spawns) != self.n_robots:
            raise ValueError("set_map keeps the grid size and the number of robots")
        self.obstacles = np.array(obstacles, dtype=bool)
        self.spawns = tuple((int(r), int(c)) for r, c in spawns)
        self.goals = tuple((int(r), int(c)) for r, c in goals)
        self._base_cells = [_WALL if b else _FREE for b in self.obstacles.ravel().tolist()]
        self._base_grid = np.where(self.obstacles, OBSTACLE, EMPTY).astype(np.int8)
        self._distances = (
            [shortest_distances(self.obstacles, g).tolist() for g in self.goals]
            if self.reward_closer
            else None
        )

    def reset(self) -> None:
        """Put every robot back on its spawn; zero the counters."""
        self.grid[:] = self._base_grid
        cells = list(self._base_cells)
        cols = self.cols
        for i, (r, c) in enumerate(self.spawns):
            cells[r * cols + c] = i
            self.grid[r, c] = ROBOT
        self._cells = cells
        self.positions = list(self.spawns)
        self.done = [False] * self.n_robots
        self.moves = [0] * self.n_robots
        self.collisions = [0] * self.n_robots
        self.returns = [0.0] * self.n_robots

    def move(self, i: int, action: int) -> tuple[int, float]:
        """Apply robot ``i``'s action; return ``(outcome, reward)``.

        The outcome is MOVED, BLOCKED or DELIVERED. ``action`` must be a valid
        int in 0..3 and robot ``i`` must not be done: the callers check.
        """
        r, c = self.positions[i]
        dr, dc = DELTAS[action]
        nr = r + dr
        nc = c + dc
        cols = self.cols
        self.moves[i] += 1
        cells = self._cells
        if 0 <= nr < self.rows and 0 <= nc < cols and cells[nr * cols + nc] == _FREE:
            cells[r * cols + c] = _FREE
            self.grid[r, c] = EMPTY
            self.positions[i] = (nr, nc)
            if (nr, nc) == self.goals[i]:
                self.done[i] = True
                outcome = DELIVERED
                if not self.remove_finished:
                    cells[nr * cols + nc] = i
                    self.grid[nr, nc] = ROBOT
            else:
                outcome = MOVED
                cells[nr * cols + nc] = i
                self.grid[nr, nc] = ROBOT
            reward = self.rewards[outcome]
            if self._distances is not None:
                dist = self._distances[i]
                reward += self.reward_closer * (dist[r][c] - dist[nr][nc])
        else:
            self.collisions[i] += 1
            outcome = BLOCKED
            reward = self.rewards[BLOCKED]
        self.returns[i] += reward
        return outcome, reward

    def on_grid(self, i: int) -> bool:
        """Whether robot ``i`` occupies a cell (False once removed)."""
        r, c = self.positions[i]
        return self._cells[r * self.cols + c] == i

    def occupancy(self) -> np.ndarray:
        """int16 ``(rows, cols)``: 0 free, ``i + 1`` robot ``i``, ``n_robots + 1`` obstacle."""
        cells = np.asarray(self._cells, dtype=np.int16).reshape(self.rows, self.cols)
        codes = np.where(cells == _FREE, 0, cells + 1)
        return np.where(cells == _WALL, self.n_robots + 1, codes).astype(np.int16)

    def restore(self, snapshot: tuple) -> None:
        """Set the robots to ``(positions, done)``, tuples per robot (counters are left as they are)."""
        positions, done = snapshot
        self.grid[:] = self._base_grid
        cells = list(self._base_cells)
        for i, ((r, c), finished) in enumerate(zip(positions, done)):
            if finished and self.remove_finished:
                continue
            cells[r * self.cols + c] = i
            self.grid[r, c] = ROBOT
        self._cells = cells
        self.positions = list(positions)
        self.done = list(done)
