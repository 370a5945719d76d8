"""What a shared policy is given beside the rules, batched: egocentric views with distances, free moves, moves to go.

Computed from the core's own arrays (a :class:`Boards`: padded flat grids
of EMPTY / ROBOT / OBSTACLE codes, each robot's cell and delivery point),
for robot ``robots[j]`` of warehouse ``ks[j]``:

* :func:`features`: the policy's input vector. The shelves, the other
  robots and the delivery point in a ``(2 rows - 1) x (2 cols - 1)`` window
  centred on the robot (cells off the grid count as shelves), flattened cell
  by cell with the planes innermost; then the offset to the delivery point
  ``(d_row / rows, d_col / cols)`` and its signs. With ``distances`` other
  than ``"none"``, a fourth plane holds each cell's moves to the delivery
  point minus the robot's own, over ``rows + cols`` and clipped to [-1, 1]
  (1 on blocked, unreachable and off-grid cells, and everywhere when the
  robot itself cannot reach it), and four flags close the vector, one per
  action, set where the move brings the robot one move closer.
  ``"shelves"`` finds the moves around the shelves, ``"shelves+robots"``
  around the other robots' cells too (the delivery point itself is never
  blocked).
* :func:`free_moves`: the moves not into a shelf, the edge or another robot
  (all four where all four are blocked: the robot must move).
* :func:`goal_moves`: the moves to the delivery point around the shelves
  (-1 where it cannot be reached).

:func:`boards_of` views a batch :class:`~warehouse_env.batch.state.State`;
:func:`boards_from_channels` reads ``"channels"`` observations (planes of
shelves, the robot, other robots, its delivery point), one board per
observation. The ``"numba"`` backend runs compiled kernels
(:mod:`~warehouse_env.batch.feature_kernels`), ``"numpy"`` batched
relaxation; both give identical results.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.util import find_spec
from typing import Literal

import numpy as np

from warehouse_env.batch.state import Rules, State
from warehouse_env.core import DELTAS, EMPTY, OBSTACLE, ROBOT

Distances = Literal["none", "shelves", "shelves+robots"]
DISTANCES: tuple[str, ...] = ("none", "shelves", "shelves+robots")
"""What the distance features go around: nothing (no distance features), the shelves, the shelves and the other robots."""


@dataclass(frozen=True)
class Boards:
    """K padded flat grids and their N robots: ``grid`` int8 ``(K, cells)``, ``positions``, ``goals`` intp ``(K, N)``."""

    grid: np.ndarray
    positions: np.ndarray
    goals: np.ndarray
    rows: int
    cols: int
    pad: int
    """Width of the obstacle border around each grid (at least 1)."""
    backend: Literal["numba", "numpy"]

    @property
    def width(self) -> int:
        """Padded columns."""
        return self.cols + 2 * self.pad

    @property
    def deltas(self) -> np.ndarray:
        """intp ``(4,)``: each action's offset in a padded flat grid."""
        return np.array([dr * self.width + dc for dr, dc in DELTAS], dtype=np.intp)


def boards_of(rules: Rules, state: State) -> Boards:
    """The boards of a batch state (views: they follow the state as it changes)."""
    return Boards(state.grid, state.positions, state.goals, rules.rows, rules.cols, rules.pad, "numba")


def boards_from_channels(observations: np.ndarray, backend: Literal["numba", "numpy"] | None = None) -> Boards:
    """One board per ``"channels"`` observation of ``observations`` ``(M, 4, rows, cols)``, its robot as robot 0.

    The robot and its delivery point are the first cells of planes 1 and 3;
    shelves and other robots are where planes 0 and 2 exceed 0.5.
    """
    observations = np.asarray(observations)
    if observations.ndim != 4 or observations.shape[1] != 4:
        raise ValueError(f"expected 'channels' observations of shape (M, 4, rows, cols), got {observations.shape}")
    m, _, rows, cols = observations.shape
    grid = np.full((m, rows + 2, cols + 2), OBSTACLE, dtype=np.int8)
    inner = grid[:, 1:-1, 1:-1]
    inner[:] = np.where(observations[:, 0] > 0.5, OBSTACLE, np.where(observations[:, 2] > 0.5, ROBOT, EMPTY))
    here = observations[:, 1].reshape(m, rows * cols).argmax(axis=1)
    goal = observations[:, 3].reshape(m, rows * cols).argmax(axis=1)

    def padded(cell):
        return ((cell // cols + 1) * (cols + 2) + cell % cols + 1).astype(np.intp)[:, None]

    return Boards(grid.reshape(m, -1), padded(here), padded(goal), rows, cols, 1, _backend(backend))


def feature_size(rows: int, cols: int, distances: Distances) -> int:
    """Length of :func:`features`' vector on a ``rows`` x ``cols`` grid."""
    _check_distances(distances)
    planes, extra = (3, 4) if distances == "none" else (4, 8)
    return planes * (2 * rows - 1) * (2 * cols - 1) + extra


def features(boards: Boards, ks: np.ndarray, robots: np.ndarray, distances: Distances, out: np.ndarray) -> None:
    """Write robot ``robots[j]`` of warehouse ``ks[j]``'s feature vector into float32 ``out[j]`` (module docstring)."""
    _check_distances(distances)
    mode = DISTANCES.index(distances)
    if not ks.size:
        return
    if boards.backend == "numba":
        from warehouse_env.batch import feature_kernels

        feature_kernels.features(boards.grid, boards.positions, boards.goals, ks, robots, boards.pad, boards.rows,
                                 boards.cols, boards.deltas, mode, out)
        return
    rows, cols, pad, width = boards.rows, boards.cols, boards.pad, boards.width
    m = np.arange(ks.size)
    here, goal = boards.positions[ks, robots], boards.goals[ks, robots]
    grid = boards.grid[ks]
    r, c = here // width - pad, here % width - pad
    window_r = r[:, None] - (rows - 1) + np.arange(2 * rows - 1)
    window_c = c[:, None] - (cols - 1) + np.arange(2 * cols - 1)
    inside = (((window_r >= 0) & (window_r < rows))[:, :, None] & ((window_c >= 0) & (window_c < cols))[:, None, :])
    cells = (window_r + pad)[:, :, None] * width + (window_c + pad)[:, None, :]
    cells = np.where(inside, cells, 0)
    codes = np.take_along_axis(grid, cells.reshape(ks.size, -1), axis=1).reshape(cells.shape)
    planes = [
        np.where(inside, codes == OBSTACLE, True),
        inside & (codes == ROBOT) & (cells != here[:, None, None]),
        inside & (cells == goal[:, None, None]),
    ]
    offset = np.stack([goal // width - pad - r, goal % width - pad - c], axis=1).astype(np.float32)
    extra = [offset * np.array([1.0 / rows, 1.0 / cols], dtype=np.float32), np.sign(offset)]
    if mode:
        far = grid.shape[1]
        dist = _relaxed_distances(boards, grid, here, goal, around_robots=mode == 2)
        own = dist[m, here]
        near = np.take_along_axis(dist, cells.reshape(ks.size, -1), axis=1).reshape(cells.shape)
        relative = np.clip((near - own[:, None, None]).astype(np.float32) / np.float32(rows + cols), -1.0, 1.0)
        reachable = inside & (near < far) & (own < far)[:, None, None]
        planes.append(np.where(reachable, relative, np.float32(1.0)))
        step = dist[m[:, None], here[:, None] + boards.deltas]
        extra.append((step == own[:, None] - 1).astype(np.float32))
    size = len(planes) * cells[0].size
    out[:, :size] = np.stack(planes, axis=-1).reshape(ks.size, size)
    out[:, size:] = np.concatenate(extra, axis=1)


def idle_features(rows: int, cols: int, distances: Distances) -> np.ndarray:
    """float32 ``(feature_size,)``: what an idle slot sees, the features of an empty view from the top-left corner.

    No robot, no delivery point and no distances: the shelf plane is 1 on the
    window's cells off the grid, the distance plane (if any) 1 everywhere,
    everything else 0.
    """
    planes = 3 if distances == "none" else 4
    out = np.zeros(feature_size(rows, cols, distances), dtype=np.float32)
    window = out[: planes * (2 * rows - 1) * (2 * cols - 1)].reshape(2 * rows - 1, 2 * cols - 1, planes)
    window[: rows - 1, :, 0] = window[:, : cols - 1, 0] = 1.0
    if planes == 4:
        window[..., 3] = 1.0
    return out


def free_moves(boards: Boards, ks: np.ndarray, robots: np.ndarray) -> np.ndarray:
    """bool ``(M, 4)``: the moves of robot ``robots[j]`` of warehouse ``ks[j]`` into an empty cell (all four if none)."""
    targets = boards.positions[ks, robots][:, None] + boards.deltas
    free = boards.grid[ks[:, None], targets] == EMPTY
    free[~free.any(axis=1)] = True
    return free


def goal_moves(boards: Boards, ks: np.ndarray, robots: np.ndarray) -> np.ndarray:
    """int64 ``(M,)``: moves from robot ``robots[j]`` of warehouse ``ks[j]`` to its delivery point around the shelves (-1: none)."""
    here, goal = boards.positions[ks, robots], boards.goals[ks, robots]
    if boards.backend == "numba":
        from warehouse_env.batch import feature_kernels

        out = np.empty(ks.size, dtype=np.int64)
        feature_kernels.goal_moves(boards.grid, boards.positions, boards.goals, ks, robots, boards.deltas, out)
        return out
    grid = boards.grid[ks]
    dist = _relaxed_distances(boards, grid, here, goal, around_robots=False)[np.arange(ks.size), here]
    return np.where(dist < grid.shape[1], dist, -1).astype(np.int64)


def _relaxed_distances(boards: Boards, grid: np.ndarray, here: np.ndarray, goal: np.ndarray,
                       around_robots: bool) -> np.ndarray:
    """int ``(M, cells)``: moves from each cell to ``goal[j]`` in ``grid[j]``, ``cells`` where blocked or unreachable.

    Blocked: obstacles, and with ``around_robots`` robots other than at
    ``here[j]`` and ``goal[j]``. Every cell takes the least of its neighbours
    plus one, all at once, until nothing changes.
    """
    m = np.arange(grid.shape[0])
    blocked = grid == OBSTACLE
    if around_robots:
        blocked |= grid == ROBOT
        blocked[m, here] = blocked[m, here] & (grid[m, here] == OBSTACLE)
        blocked[m, goal] = grid[m, goal] == OBSTACLE
    far = grid.shape[1]
    dist = np.full(grid.shape, far, dtype=np.int64)
    dist[m, goal] = np.where(blocked[m, goal], far, 0)
    rows, cols, pad, width = boards.rows, boards.cols, boards.pad, boards.width
    inner = ((np.arange(rows)[:, None] + pad) * width + np.arange(cols) + pad).ravel()
    neighbours = inner[:, None] + boards.deltas
    free = ~blocked[:, inner]
    while True:
        relaxed = np.where(free, np.minimum(dist[:, inner], dist[:, neighbours].min(axis=2) + 1), far)
        if np.array_equal(relaxed, dist[:, inner]):
            return dist
        dist[:, inner] = relaxed


def _check_distances(distances) -> None:
    if distances not in DISTANCES:
        raise ValueError(f"distances must be one of {', '.join(DISTANCES)}, got {distances!r}")


def _backend(backend):
    if backend is None:
        return "numba" if find_spec("numba") is not None else "numpy"
    if backend not in ("numba", "numpy"):
        raise ValueError(f"backend must be 'numba', 'numpy' or None (numba where installed), got {backend!r}")
    return backend
