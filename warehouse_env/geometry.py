"""Grid geometry of a map: the four moves, shortest-path distances, connected regions, open moves.

Plain functions of an obstacle mask, with no robots: the layout of
:mod:`warehouse_env.core`, the config's checks and the random maps use them.
Coordinates are ``(row, col)``.
"""

from __future__ import annotations

from collections import deque

import numpy as np

Cell = tuple[int, int]

ACTION_NAMES = ("right", "left", "up", "down")
DELTAS: tuple[Cell, ...] = ((0, 1), (0, -1), (-1, 0), (1, 0))
N_ACTIONS = 4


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
    they move). The moves of :attr:`warehouse_env.core.Layout.targets`.
    """
    rows, cols = obstacles.shape
    free = np.zeros((rows + 2, cols + 2), dtype=bool)
    free[1:-1, 1:-1] = ~np.asarray(obstacles, dtype=bool)
    moves = np.empty((rows, cols, N_ACTIONS), dtype=np.int8)
    for a, (dr, dc) in enumerate(DELTAS):
        moves[:, :, a] = free[1 + dr : 1 + dr + rows, 1 + dc : 1 + dc + cols]
    return moves


def region_cells(obstacles: np.ndarray, start: Cell) -> tuple[Cell, ...]:
    """The free cells of the region ``start`` lies in, row by row: where a robot spawned there can go."""
    labels = connected_components(obstacles)
    rows, cols = np.nonzero(labels == labels[start])
    return tuple(zip(rows.tolist(), cols.tolist()))
