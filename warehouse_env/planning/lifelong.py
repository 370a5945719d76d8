"""A planning baseline for lifelong tasks: PIBT adapted to the env's one-robot-at-a-time moves.

:meth:`LifelongPlanner.plan` gives, for one cycle, every robot's action and
the next cycle's priorities from the robots' cells, their current delivery
points and their priorities. The planner keeps nothing between calls but what
the map fixes: its moves (the core's :func:`~warehouse_env.core.open_moves`)
and one shortest-distance table per delivery cell
(:func:`~warehouse_env.core.shortest_distances`; delivery points repeat, so
the tables are cached by cell).

The rule is PIBT (priority inheritance with backtracking, Okumura et al.):
robots choose in priority order, each the free neighbour closest to its
delivery point by true shortest-path distance, else staying (the wait
action); a robot that wants the cell of a robot yet to choose pushes it out,
and the pushed robot then chooses (it must leave), backtracking to the
pusher's next choice if it cannot. The env moves robots one at a time in
index order, into a cell only if it is free at that moment, so PIBT's moves
are changed in three ways, and every planned move succeeds (no blocked moves):

* A robot may follow into the cell of a robot that moves *before* it in index
  order (lower index), which has left by then; never into the cell of a later
  robot, which is still there. A chain of followers has its lowest index at
  the front, so no swap or rotation is planned (neither is executable).
* A robot whose way is held by a later robot waits this cycle and pushes that
  robot out (once no move of the cycle is tentative); the cell is kept empty
  for the rest of the cycle, so the robot can take it next cycle. A robot
  choosing freely does this for a closer cell; a pushed robot that cannot
  leave does it for any cell, so a free cell works its way back to it.
* A robot in a dead end (a cell that pruning the grid's leaves removes) whose
  one way out is held by a robot waiting to come in is given a priority above
  that robot's for the next cycle, so it gets out first (plain PIBT is stuck
  there: the two would have to swap).

Priorities rotate so nobody starves: each robot's priority is the cycles since
its last delivery plus a fixed fraction below one that breaks ties
(:func:`first_priorities`), so the robot that has waited longest chooses
first and drops to the back once it delivers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from warehouse_env.config import WarehouseConfig
from warehouse_env.core import DELTAS, WAIT, Cell, open_moves, shortest_distances

_KEPT_EMPTY = -1
"""The holder of a cell kept empty for this cycle (a robot was pushed out of it)."""


class LifelongPlanner:
    """One cycle's actions for every robot on a fixed map (see the module's docstring for the rule).

    ``obstacles`` is the bool ``(rows, cols)`` mask of the map. :meth:`plan`
    is a function of its arguments (what it caches is the map's), so the same
    inputs give the same actions.
    """

    def __init__(self, obstacles: np.ndarray):
        if isinstance(obstacles, WarehouseConfig):
            raise TypeError("LifelongPlanner takes the map's obstacle mask (env.world.layout.obstacles); "
                            "to play a config, call play_lifelong(parallel_env(config))")
        obstacles = np.asarray(obstacles, dtype=bool)
        if obstacles.ndim != 2 or not obstacles.size:
            raise ValueError(
                f"the planner needs the map's obstacle mask, a bool (rows, cols) array, got shape {obstacles.shape}"
            )
        self.obstacles = obstacles
        self.rows, self.cols = rows, cols = obstacles.shape
        self._far = rows * cols  # the distance of cells that cannot reach a delivery point
        moves = open_moves(obstacles)
        self._moves = [
            tuple((a, (r + dr) * cols + c + dc) for a, (dr, dc) in enumerate(DELTAS) if moves[r, c, a])
            for r in range(rows) for c in range(cols)
        ]
        self._tables: dict[int, list[int]] = {}
        self._exits = _dead_end_exits(self._moves, obstacles.ravel().tolist())

    def distances(self, goal: Cell) -> list[int]:
        """Shortest-path moves from every cell (flat, ``row * cols + col``) to ``goal``; cached by cell."""
        key = goal[0] * self.cols + goal[1]
        table = self._tables.get(key)
        if table is None:
            d = shortest_distances(self.obstacles, goal)
            table = self._tables[key] = np.where(d < 0, self._far, d).ravel().tolist()
        return table

    def plan(self, positions: Sequence[Cell], goals: Sequence[Cell],
             priorities: Sequence[float]) -> tuple[list[int], list[float]]:
        """One cycle: every robot's action (0-3 a move, :data:`WAIT` to stay) and the next cycle's priorities.

        ``positions`` and ``goals`` are the robots' cells and current delivery
        points, ``priorities`` one number per robot (higher chooses first; ties
        go to the lower index; start from :func:`first_priorities`). Played in
        index order under the env's rule, no move is blocked.
        """
        n, cols = len(positions), self.cols
        if not len(goals) == len(priorities) == n:
            raise ValueError(f"give one goal and one priority per robot: {n} positions, {len(goals)} goals, "
                             f"{len(priorities)} priorities")
        here = [r * cols + c for r, c in positions]
        now = {cell: i for i, cell in enumerate(here)}
        if len(now) != n:
            raise ValueError("two robots share a cell: give each robot its own cell")
        tables = [self.distances(g) for g in goals]
        moves = self._moves
        held: dict[int, int] = {}  # cell -> the robot that ends the cycle there (or _KEPT_EMPTY)
        to = [-1] * n  # the cell each robot ends the cycle on (-1: not chosen yet)
        act = [WAIT] * n

        def choose(i: int, pushed: bool) -> bool:
            """Robot ``i`` chooses its cell; False when it must stay although it was pushed."""
            u, dist = here[i], tables[i]
            options = [(dist[v] * 3 + (0 if j is None else 1 if j < i else 2), a, v)
                       for a, v in moves[u] for j in (now.get(v),)]
            options.append((dist[u] * 3, WAIT, u))
            options.sort()
            clear = -1  # a cell held by a later robot that has not chosen (closer, unless i was pushed)
            for _, a, v in options:
                if v in held:
                    continue
                if v == u:  # stay (a pushed robot never gets here: its pusher holds u)
                    if options[0][2] != u:
                        waits.append((i, options[0][2]))
                    break
                j = now.get(v)
                if j is not None and j > i:  # j moves after i: the cell is not free when i moves
                    if clear < 0 and to[j] < 0 and (pushed or dist[v] < dist[u]):
                        clear = v
                    continue
                held[v], to[i], act[i] = i, v, a
                if j is not None and to[j] < 0 and not choose(j, True):
                    continue  # j stays on v (it holds v now): try the next cell
                return True
            held[u], to[i], act[i] = i, u, WAIT
            if clear >= 0:  # wait, and push the later robot out of the cell (once no move is tentative)
                clears.append(clear)
            return not pushed

        clears: list[int] = []  # cells to push a later robot out of, once no move is tentative
        waits: list[tuple[int, int]] = []  # (robot, the best cell it waits for)
        for i in sorted(range(n), key=lambda i: -priorities[i]):
            if to[i] < 0:
                choose(i, False)
            while clears:
                v = clears.pop()
                j = now[v]
                if to[j] < 0:
                    held[v] = _KEPT_EMPTY
                    choose(j, True)  # if it cannot move it holds the cell again
        after = [p % 1.0 if to[i] != here[i] and tables[i][to[i]] == 0 else p + 1.0
                 for i, p in enumerate(priorities)]
        for i, v in waits:  # a robot in a dead end, in the way, goes first next cycle to get out
            j = now.get(v)
            if j is not None and to[j] == v and self._exits[v] == here[i]:
                after[j] = max(after[j], after[i] // 1.0 + 1.0 + after[j] % 1.0)
        return act, after

    def greedy(self, positions: Sequence[Cell], goals: Sequence[Cell]) -> list[int]:
        """A naive comparison: every robot steps towards its delivery point, ignoring the others, never waiting.

        The first open move (in action order) to a closer cell by shortest-path
        distance; :data:`WAIT` only where no move gets closer (the delivery
        point is cut off). Under the env's rule a move into a robot's cell is blocked.
        """
        cols, moves, acts = self.cols, self._moves, []
        for (r, c), goal in zip(positions, goals):
            dist, u = self.distances(goal), r * cols + c
            acts.append(next((a for a, v in moves[u] if dist[v] < dist[u]), WAIT))
        return acts


def _dead_end_exits(moves: list[tuple], blocked: list[bool]) -> list[int]:
    """For every cell in a dead end (pruned as the grid's leaves are removed, one by one), its way out; else -1."""
    degree = [len(m) for m in moves]
    exits = [-1] * len(moves)
    leaves = [k for k, d in enumerate(degree) if d == 1 and not blocked[k]]
    gone = [False] * len(moves)
    while leaves:
        k = leaves.pop()
        gone[k] = True
        for _, w in moves[k]:
            if not gone[w]:
                exits[k] = w
                degree[w] -= 1
                if degree[w] == 1:
                    leaves.append(w)
    return exits


def first_priorities(n_robots: int) -> list[float]:
    """Each robot's tie-breaking fraction, in [0, 1), all distinct (robot 0 highest)."""
    return [(n_robots - i) / (n_robots + 1) for i in range(n_robots)]
