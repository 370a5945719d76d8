"""The checks of a config's map: cells on the grid, distinct spawns and goals off the obstacles, goals reachable.

:class:`~warehouse_env.config.WarehouseConfig` runs them in ``__post_init__``,
after its size and field checks: :func:`cells_of` for each of ``obstacles``,
``spawns`` and ``goals``, then :func:`check_map`. Each bad map is one clear
error naming the cell and how to fix it.
"""

from __future__ import annotations

import numpy as np

from warehouse_env.geometry import Cell, connected_components


def cells_of(name: str, value, rows: int, cols: int) -> tuple[Cell, ...]:
    """``value`` as a tuple of int ``(row, col)`` pairs on the ``rows x cols`` grid, or a clear error."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise TypeError(f"{name} must be a sequence of (row, col) pairs, got {value!r}")
    cells = []
    for k, cell in enumerate(value):
        if isinstance(cell, (str, bytes)) or not hasattr(cell, "__len__") or len(cell) != 2:
            raise TypeError(f"{name}[{k}] must be a (row, col) pair, got {cell!r}")
        r, c = cell
        for coord in (r, c):
            if isinstance(coord, bool) or not isinstance(coord, (int, np.integer)):
                raise TypeError(f"{name}[{k}] = {cell!r}: coordinates must be ints")
        r, c = int(r), int(c)
        if not (0 <= r < rows and 0 <= c < cols):
            raise ValueError(
                f"{name}[{k}] = {(r, c)} is off the {rows}x{cols} grid "
                f"(rows 0..{rows - 1}, cols 0..{cols - 1}); move it onto the grid "
                "(a new rows or cols needs its own obstacles, spawns and goals: "
                "WarehouseConfig.from_ascii or WarehouseConfig.random make all of them)"
            )
        cells.append((r, c))
    return tuple(cells)


def check_map(config) -> None:
    """A clear error unless ``config``'s map is playable.

    ``config`` is a :class:`~warehouse_env.config.WarehouseConfig` whose cells
    :func:`cells_of` has checked: at least one robot, one goal per spawn, each
    obstacle listed once, spawns and goals distinct and off the obstacles, room
    for ``random_maps`` to draw, and each goal reachable from its spawn.
    """
    spawns, goals = config.spawns, config.goals
    if not spawns:
        raise ValueError("spawns is empty: a warehouse needs at least one robot")
    if len(goals) != len(spawns):
        raise ValueError(
            f"{len(spawns)} spawns but {len(goals)} goals: give one delivery point per robot"
        )
    obstacles = set(config.obstacles)
    if len(obstacles) != len(config.obstacles):
        twice = next(cell for k, cell in enumerate(config.obstacles) if cell in config.obstacles[:k])
        raise ValueError(f"obstacles lists {twice} twice; list each obstacle cell once")
    for name, cells in (("spawns", spawns), ("goals", goals)):
        seen: dict[Cell, int] = {}
        for k, cell in enumerate(cells):
            if cell in obstacles:
                raise ValueError(f"{name}[{k}] = {cell} is on an obstacle; move it or remove the obstacle")
            if cell in seen:
                raise ValueError(
                    f"{name}[{seen[cell]}] and {name}[{k}] are both {cell}: "
                    f"two robots cannot share a {name[:-1]}; give each robot its own"
                )
            seen[cell] = k
    n_cells = config.rows * config.cols
    if config.random_maps is not None and 2 * len(spawns) > n_cells:
        raise ValueError(
            f"random_maps draws {2 * len(spawns)} distinct spawn and delivery cells for "
            f"{len(spawns)} robots but the {config.rows}x{config.cols} grid has {n_cells}; "
            "use a bigger grid or fewer robots"
        )
    labels = connected_components(config.obstacle_mask())
    for k, (spawn, goal) in enumerate(zip(spawns, goals)):
        if spawn == goal:
            raise ValueError(f"robot_{k} spawns on its own delivery point {goal}; move one of them")
        if labels[spawn] != labels[goal]:
            raise ValueError(
                f"robot_{k}'s delivery point {goal} cannot be reached from its spawn {spawn}: "
                "obstacles wall it off; remove an obstacle or move the delivery point"
            )


def check_tasks(config) -> None:
    """A clear error unless ``config``'s task options fit together (after :func:`check_map`).

    Lifelong tasks need an observation that shows the delivery point, robots
    that never finish (``finished="park"``), no distance shaping, the spawns
    in one region and more task cells than robots, each in that region.
    """
    if not config.lifelong:
        if config.task_cells is not None:
            raise ValueError("task_cells only applies to tasks='lifelong'; leave it None or set tasks='lifelong'")
        return
    if config.observation == "paper":
        raise ValueError("tasks='lifelong' needs an observation that shows the delivery point: "
                         "observation='channels' or 'local' (the report's 'paper' matrix shows none)")
    if config.finished != "park":
        raise ValueError("tasks='lifelong': robots never finish, so finished must stay 'park' (the default)")
    if config.reward_closer:
        raise ValueError("reward_closer (distance shaping) is not available with tasks='lifelong': leave it 0")
    if config.task_cells is not None and config.random_maps is not None:
        raise ValueError("task_cells cannot be given with random_maps (each episode draws a new map): leave it None")
    if config.random_maps is not None:
        return
    labels = connected_components(config.obstacle_mask())
    region = labels[config.spawns[0]]
    for k, spawn in enumerate(config.spawns):
        if labels[spawn] != region:
            raise ValueError(f"tasks='lifelong' needs every robot in one region, but obstacles wall robot_{k} "
                             f"at {spawn} off robot_0 at {config.spawns[0]}; remove an obstacle or move a spawn")
    cells = config.task_cells
    if cells is None:
        count = int((labels == region).sum())
    else:
        if len(set(cells)) != len(cells):
            raise ValueError("task_cells lists a cell twice; list each task cell once")
        for k, cell in enumerate(cells):
            if labels[cell] != region:
                raise ValueError(f"task_cells[{k}] = {cell} is an obstacle or walled off from the robots; "
                                 "list only free cells the robots can reach")
        count = len(cells)
    if count <= config.n_robots:
        raise ValueError(f"tasks='lifelong' draws delivery points from {count} task cells for {config.n_robots} "
                         "robots: give more task cells than robots (or fewer robots)")
