"""What robots see, batched: the observation modes and the action mask over a :class:`State`.

The same encodings as :mod:`warehouse_env.observations`, for M robots at once:
robot ``robots[j]`` of warehouse ``ks[j]`` is written into ``out[j]``. These
are the numpy backend's; :mod:`~warehouse_env.batch.backends` runs a call on
the rules' backend.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from warehouse_env.batch.rules import Rules, State, row_col
from warehouse_env.core import OBSTACLE, ROBOT, SELF


def observation_shape(rules: Rules) -> tuple[tuple[int, ...], type]:
    """``(shape, dtype)`` of one robot's observation in the config's mode, before ``flatten``."""
    config = rules.config
    if config.observation == "paper":
        return (rules.rows, rules.cols), np.int8
    if config.observation == "channels":
        return (4, rules.rows, rules.cols), np.float32
    side = 2 * config.view_radius + 1
    return (3, side, side), np.float32


def encode(rules: Rules, state: State, ks: np.ndarray, robots: np.ndarray, out: np.ndarray) -> None:
    """Write the observation of robot ``robots[j]`` of warehouse ``ks[j]`` into ``out[j]``.

    ``out`` has shape ``(M, *shape)`` and the dtype of :func:`observation_shape`.
    ``"paper"``: the grid with 1 on the robot's cell. ``"channels"``: planes of
    obstacles, the robot, other robots (the robot's own cell cleared unless it
    was removed) and its goal. ``"local"``: the window of radius r around the
    robot (padding counts as blocked): blocked cells, other robots, and the goal
    clipped onto the window.
    """
    mode, park = rules.config.observation, rules.config.finished == "park"
    p, rows, cols = rules.pad, rules.rows, rules.cols
    m = np.arange(ks.size)
    positions = state.positions[ks, robots]
    rc = row_col(rules, positions)
    on_grid = ~state.done[ks, robots] | park
    padded = state.grid.reshape(-1, rows + 2 * p, rules.width)
    if mode == "local":
        side = 2 * p + 1
        windows = sliding_window_view(padded, (side, side), axis=(1, 2))[ks, rc[:, 0], rc[:, 1]]
        np.equal(windows, OBSTACLE, out=out[:, 0], casting="unsafe")
        np.equal(windows, ROBOT, out=out[:, 1], casting="unsafe")
        out[m[on_grid], 1, p, p] = 0.0
        out[:, 2] = 0.0
        goal = row_col(rules, state.goals[ks, robots])
        offset = np.clip(goal - rc, -p, p) + p
        out[m, 2, offset[:, 0], offset[:, 1]] = 1.0
        return
    grid = padded[:, p : p + rows, p : p + cols]
    cell = rc[:, 0] * cols + rc[:, 1]
    if mode == "paper":
        flat = out.reshape(-1, rows * cols)
        np.take(np.ascontiguousarray(grid).reshape(-1, rows * cols), ks, axis=0, out=flat)
        flat[m, cell] = SELF
        return
    planes = out.reshape(-1, 4, rows * cols)
    np.equal(grid[ks], OBSTACLE, out=out[:, 0], casting="unsafe")
    out[:, 1] = 0.0
    np.equal(grid[ks], ROBOT, out=out[:, 2], casting="unsafe")
    out[:, 3] = 0.0
    planes[m, 1, cell] = 1.0
    planes[m[on_grid], 2, cell[on_grid]] = 0.0
    goal = row_col(rules, state.goals[ks, robots])
    planes[m, 3, goal[:, 0] * cols + goal[:, 1]] = 1.0


def action_masks(rules: Rules, state: State, ks: np.ndarray, robots: np.ndarray) -> np.ndarray:
    """int8 ``(M, 4)``: 1 where robot ``robots[j]``'s move is not blocked by a wall or an obstacle."""
    targets = state.positions[ks, robots][:, None] + rules.deltas
    return (~state.walls[ks[:, None], targets]).view(np.int8)
