"""The compiled counterparts of :mod:`~warehouse_env.batch.features` (numba, cached on disk like the kernels).

A breadth-first search from the delivery point per robot replaces the
numpy path's relaxation; both give the same moves.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from warehouse_env.core import OBSTACLE, ROBOT


@njit(cache=True)
def _search(grid, k, here, goal, around_robots, deltas, dist, queue):
    """Moves from every padded cell of ``grid[k]`` to ``goal`` into ``dist`` (``dist.size`` where blocked or unreachable)."""
    far = dist.size
    dist[:] = far
    if grid[k, goal] == OBSTACLE:
        return
    dist[goal] = 0
    queue[0] = goal
    head, tail = 0, 1
    while head < tail:
        cell = queue[head]
        head += 1
        for a in range(deltas.size):
            near = cell + deltas[a]
            if dist[near] != far:
                continue
            code = grid[k, near]
            if code == OBSTACLE or (around_robots and code == ROBOT and near != here and near != goal):
                continue
            dist[near] = dist[cell] + 1
            queue[tail] = near
            tail += 1


@njit(cache=True)
def features(grid, positions, goals, ks, robots, pad, rows, cols, deltas, mode, out):
    """The feature vector of robot ``robots[j]`` of warehouse ``ks[j]`` into ``out[j]`` (``mode``: index in DISTANCES)."""
    width = cols + 2 * pad
    cells = grid.shape[1]
    dist = np.empty(cells, dtype=np.int64)
    queue = np.empty(cells, dtype=np.int64)
    planes = 3 if mode == 0 else 4
    side_r, side_c = 2 * rows - 1, 2 * cols - 1
    scale_r, scale_c = np.float32(1.0 / rows), np.float32(1.0 / cols)
    span = np.float32(rows + cols)
    for j in range(ks.size):
        k = ks[j]
        here, goal = positions[k, robots[j]], goals[k, robots[j]]
        r, c = here // width - pad, here % width - pad
        own = cells
        if mode:
            _search(grid, k, here, goal, mode == 2, deltas, dist, queue)
            own = dist[here]
        for wr in range(side_r):
            gr = r - (rows - 1) + wr
            for wc in range(side_c):
                gc = c - (cols - 1) + wc
                o = (wr * side_c + wc) * planes
                if 0 <= gr < rows and 0 <= gc < cols:
                    cell = (gr + pad) * width + gc + pad
                    code = grid[k, cell]
                    out[j, o] = code == OBSTACLE
                    out[j, o + 1] = code == ROBOT and cell != here
                    out[j, o + 2] = cell == goal
                    if mode:
                        d = dist[cell]
                        if d < cells and own < cells:
                            out[j, o + 3] = min(max(np.float32(d - own) / span, np.float32(-1.0)), np.float32(1.0))
                        else:
                            out[j, o + 3] = 1.0
                else:
                    out[j, o] = 1.0
                    out[j, o + 1] = 0.0
                    out[j, o + 2] = 0.0
                    if mode:
                        out[j, o + 3] = 1.0
        e = side_r * side_c * planes
        dr, dc = goal // width - pad - r, goal % width - pad - c
        out[j, e] = np.float32(dr) * scale_r
        out[j, e + 1] = np.float32(dc) * scale_c
        out[j, e + 2] = np.sign(dr)
        out[j, e + 3] = np.sign(dc)
        if mode:
            for a in range(deltas.size):
                out[j, e + 4 + a] = dist[here + deltas[a]] == own - 1


@njit(cache=True)
def goal_moves(grid, positions, goals, ks, robots, deltas, out):
    """Moves from robot ``robots[j]`` of warehouse ``ks[j]`` to its delivery point around the shelves into ``out[j]`` (-1: none)."""
    cells = grid.shape[1]
    dist = np.empty(cells, dtype=np.int64)
    queue = np.empty(cells, dtype=np.int64)
    for j in range(ks.size):
        k = ks[j]
        here = positions[k, robots[j]]
        _search(grid, k, here, goals[k, robots[j]], False, deltas, dist, queue)
        out[j] = dist[here] if dist[here] < cells else -1

