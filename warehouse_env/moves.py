"""The rules of one move: the action and cell codes, the outcomes, and the frozen :class:`Layout` of a map.

:meth:`Layout.outcome` is the successor function of one robot's move, pure:
the core's :meth:`~warehouse_env.core.Warehouse.move` applies it, the planner
searches with it. Coordinates are ``(row, col)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from warehouse_env.geometry import DELTAS, Cell, open_moves, region_cells, shortest_distances

RIGHT, LEFT, UP, DOWN, WAIT = 0, 1, 2, 3, 4

# Cell codes of the report's observation matrix (and of Warehouse.cells).
EMPTY, SELF, ROBOT, OBSTACLE = 0, 1, 2, 3

# Outcomes of one move (the report's Table I).
MOVED, BLOCKED, DELIVERED = 0, 1, 2


@dataclass(frozen=True, eq=False)
class Layout:
    """What one map fixes for every episode on it (build it with :meth:`of`; never mutate it).

    ``targets[r][c][a]`` is the cell action ``a`` leads to from ``(r, c)``
    and that cell in padded coordinates (``pad`` added), or None where the
    grid's edge or an obstacle blocks it; ``masks[r][c]`` the
    same as a read-only int8 ``(4,)`` action mask (``(5,)`` with the wait
    action, always open); ``distances[i][r][c]``
    robot ``i``'s shortest-path moves to its goal (-1: unreachable), kept
    only when ``reward_closer`` asks for shaping (else None).
    """

    obstacles: np.ndarray
    spawns: tuple[Cell, ...]
    goals: tuple[Cell, ...]
    rewards: tuple[float, float, float]
    reward_closer: float
    remove_finished: bool
    pad: int
    base_cells: np.ndarray
    """int8 ``(rows + 2 pad, cols + 2 pad)``: OBSTACLE on obstacles and the border, EMPTY elsewhere (read-only)."""
    targets: tuple
    masks: tuple
    distances: tuple | None
    wait_action: bool
    """Whether the wait action (:data:`WAIT`) is one of the actions (the masks have its entry)."""
    tasks: tuple[Cell, ...] | None
    """The cells lifelong delivery points are drawn from, row by row (None for one-shot tasks)."""

    @classmethod
    def of(cls, obstacles: np.ndarray, spawns: Sequence[Cell], goals: Sequence[Cell], *,
           rewards: tuple[float, float, float] = (-0.1, -2.0, 10.0), reward_closer: float = 0.0,
           remove_finished: bool = False, pad: int = 0, wait_action: bool = False, lifelong: bool = False,
           task_cells: Sequence[Cell] | None = None) -> Layout:
        """The layout of a map: bool ``(rows, cols)`` obstacles, one spawn and goal per robot.

        With ``lifelong``, :attr:`tasks` is ``task_cells`` (sorted row by row),
        or where None, the free cells of the first spawn's region.
        """
        obstacles = np.array(obstacles, dtype=bool)
        obstacles.flags.writeable = False
        goals = tuple((int(r), int(c)) for r, c in goals)
        moves = open_moves(obstacles)
        masks = np.concatenate([moves, np.ones((*moves.shape[:2], 1), dtype=np.int8)], axis=2) if wait_action else moves
        masks.flags.writeable = False
        targets = tuple(
            tuple(tuple(((r + dr, c + dc), (r + dr + pad, c + dc + pad)) if moves[r, c, a] else None
                        for a, (dr, dc) in enumerate(DELTAS))
                  for c in range(obstacles.shape[1]))
            for r in range(obstacles.shape[0])
        )
        distances = tuple(shortest_distances(obstacles, g).tolist() for g in goals) if reward_closer else None
        rows, cols = obstacles.shape
        base = np.full((rows + 2 * pad, cols + 2 * pad), OBSTACLE, dtype=np.int8)
        base[pad : pad + rows, pad : pad + cols] = np.where(obstacles, OBSTACLE, EMPTY)
        base.flags.writeable = False
        return cls(
            obstacles=obstacles, spawns=tuple((int(r), int(c)) for r, c in spawns), goals=goals,
            rewards=tuple(float(r) for r in rewards), reward_closer=float(reward_closer),
            remove_finished=bool(remove_finished), pad=int(pad), base_cells=base, targets=targets,
            masks=tuple(tuple(row) for row in masks), distances=distances, wait_action=bool(wait_action),
            tasks=None if not lifelong else tuple(sorted(task_cells)) if task_cells is not None
            else region_cells(obstacles, spawns[0]),
        )

    @property
    def shape(self) -> tuple[int, int]:
        return self.obstacles.shape

    def outcome(self, i: int, here: Cell, action: int, cells: np.ndarray | memoryview,
                goal: Cell) -> tuple[Cell, int, float]:
        """Robot ``i`` at ``here`` with delivery point ``goal`` takes ``action``: ``(cell after, outcome, reward)``.

        The successor function of the rules, pure, on ``cells`` (an occupancy array
        padded by :attr:`pad`, or a memoryview of one, nonzero where a robot
        stands; obstacles may be marked too): a move off the grid, into an obstacle or into a robot's
        cell is blocked (the robot stays, ``reward_blocked``); a move onto
        ``goal`` delivers; the wait action (:data:`WAIT`, where the config
        has it: the caller checks) stays put at ``reward_move`` and is never
        blocked; the shaping term ``reward_closer * (d_before - d_after)`` is
        added to unblocked moves.
        """
        if action == WAIT:
            return here, MOVED, self.rewards[MOVED]
        target = self.targets[here[0]][here[1]][action]
        if target is None or cells[target[1]]:
            return here, BLOCKED, self.rewards[BLOCKED]
        there = target[0]
        outcome = DELIVERED if there == goal else MOVED
        reward = self.rewards[outcome]
        if self.distances is not None:
            dist = self.distances[i]
            reward += self.reward_closer * (dist[here[0]][here[1]] - dist[there[0]][there[1]])
        return there, outcome, reward
