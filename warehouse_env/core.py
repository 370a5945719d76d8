"""The rules of the warehouse world, once: a frozen layout, the state of one episode, and its moves and cycles.

This module knows nothing of PettingZoo. :class:`~warehouse_env.moves.Layout` (in
:mod:`warehouse_env.moves`, with the move rule itself) is what a map fixes
(size, obstacles, spawns, goals, rewards, the open moves of every cell,
shortest-path distances); :class:`Warehouse` is one episode on a layout: the
occupancy array, the robots' cells, done flags and counters, and the rules of
a cycle (whose turn it is, who is skipped, who ends at the end of a cycle,
truncation at ``max_cycles``, ``fixed_agents``, the episode summary). The AEC
env, its parallel form, the planner and the benchmark floors all drive these
methods; :mod:`warehouse_env.batch` runs the same rules over K warehouses
(the equivalence tests bind the two).

Coordinates are ``(row, col)``, row 0 at the top, col 0 at the left.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from warehouse_env.draws import next_task
from warehouse_env.geometry import (
    ACTION_NAMES,
    DELTAS,
    N_ACTIONS,
    Cell,
    connected_components,
    open_moves,
    shortest_distances,
)
from warehouse_env.moves import (
    BLOCKED,
    DELIVERED,
    DOWN,
    EMPTY,
    LEFT,
    MOVED,
    OBSTACLE,
    RIGHT,
    ROBOT,
    SELF,
    UP,
    WAIT,
    Layout,
)

__all__ = [
    "ACTION_NAMES", "BLOCKED", "DELIVERED", "DELTAS", "DOWN", "EMPTY", "LEFT", "MOVED", "N_ACTIONS", "OBSTACLE",
    "RIGHT", "ROBOT", "SELF", "UP", "WAIT", "Cell", "Layout", "Warehouse", "connected_components", "next_mover",
    "open_moves", "shortest_distances", "summary_of",
]


class Warehouse:
    """One episode on a :class:`Layout`: the state and the rules that change it.

    Robots move one at a time; robot_0, robot_1, ... take turns in index order
    and a full pass over the robots still acting is one cycle. A robot that
    delivers is done: it parks on its goal (blocking the cell) or, with
    ``remove_finished``, leaves the grid; it moves no more. At the end of a
    cycle the robots that delivered during it end (with ``fixed_agents``, all
    end together once all have delivered), and after ``max_cycles`` cycles
    every acting robot ends, truncated.

    State (read it, never write it): ``cells`` int8, the only occupancy
    array, ``(rows + 2 pad, cols + 2 pad)`` with EMPTY, ROBOT and OBSTACLE
    codes (the border is OBSTACLE; the moves read and write it through a
    memoryview, which costs less per cell); ``positions`` list of ``(row, col)``;
    ``done``, ``moves``, ``collisions``, ``returns`` lists per robot;
    ``order`` the robots still acting, in turn order; ``turn`` the index in
    ``order`` of the robot to act; ``cycle``; ``delivered_cycle`` per robot;
    ``goals`` the robots' current delivery points (the layout's at reset);
    ``deliveries`` per robot; with lifelong tasks ``task_key`` and ``draws``
    (each robot's next draw number) of the stream of delivery points.

    Under lifelong tasks (``lifelong=True``) a robot that enters its delivery
    point counts a delivery and at once gets the next one from the stream;
    no robot is ever done, and the episode ends by truncation.

    Arguments: ``obstacles``, ``spawns``, ``goals`` and the keywords of
    :meth:`Layout.of`, plus ``max_cycles`` and ``fixed_agents``.
    """

    def __init__(self, obstacles: np.ndarray, spawns: Sequence[Cell], goals: Sequence[Cell], *,
                 rewards: tuple[float, float, float] = (-0.1, -2.0, 10.0), reward_closer: float = 0.0,
                 remove_finished: bool = False, pad: int = 0, max_cycles: int = 500, fixed_agents: bool = False,
                 wait_action: bool = False, lifelong: bool = False, task_cells: Sequence[Cell] | None = None):
        self.layout = Layout.of(obstacles, spawns, goals, rewards=rewards, reward_closer=reward_closer,
                                remove_finished=remove_finished, pad=pad, wait_action=wait_action,
                                lifelong=lifelong, task_cells=task_cells)
        self.rows, self.cols = self.layout.shape
        self.n_robots = len(spawns)
        self.max_cycles = int(max_cycles)
        self.fixed_agents = bool(fixed_agents)
        self.lifelong = bool(lifelong)
        self.reset(0 if lifelong else None)

    def set_map(self, obstacles: np.ndarray, spawns: Sequence[Cell], goals: Sequence[Cell]) -> None:
        """Replace the map (same size and robot count; lifelong tasks on its region); takes effect at :meth:`reset`."""
        if np.shape(obstacles) != (self.rows, self.cols) or len(spawns) != self.n_robots:
            raise ValueError("set_map keeps the grid size and the number of robots")
        old = self.layout
        self.layout = Layout.of(obstacles, spawns, goals, rewards=old.rewards, reward_closer=old.reward_closer,
                                remove_finished=old.remove_finished, pad=old.pad, wait_action=old.wait_action,
                                lifelong=self.lifelong)

    # Read-only views of the layout, for observers and renderers.
    obstacles = property(lambda self: self.layout.obstacles)
    spawns = property(lambda self: self.layout.spawns)
    pad = property(lambda self: self.layout.pad)

    def reset(self, task_key: int | None = None) -> None:
        """Every robot on its spawn and given its first delivery point, counters zeroed, cycle 0, robot 0's turn.

        ``task_key`` (an int in ``[0, 2**64)``, lifelong tasks only, where it
        is required) keys the episode's stream of delivery points
        (:mod:`warehouse_env.draws`).
        """
        if self.lifelong != (task_key is not None):
            raise ValueError("reset takes a task_key with lifelong tasks, and only then")
        self.place(self.layout.spawns, (False,) * self.n_robots)
        n = self.n_robots
        self.goals = list(self.layout.goals)
        self.deliveries = [0] * n
        self.draws = [0] * n
        self.task_key = task_key
        self.moves = [0] * n
        self.collisions = [0] * n
        self.returns = [0.0] * n
        self.delivered_cycle = [0] * n
        self.order = list(range(n))
        self.turn = 0
        self.cycle = 0
        self._arrived = False

    def place(self, positions: Sequence[Cell], done: Sequence[bool]) -> None:
        """Set the robots' cells and done flags (the occupancy follows; counters are left as they are)."""
        layout = self.layout
        p = layout.pad
        cells = layout.base_cells.copy()
        for (r, c), finished in zip(positions, done):
            if not (finished and layout.remove_finished):
                cells[r + p, c + p] = ROBOT
        self.cells = cells
        self._grid = memoryview(cells)  # the same cells; reading one cell here costs a third of numpy's
        self.positions = list(positions)
        self.done = list(done)

    def __getstate__(self) -> dict:
        """Pickle and deepcopy without the memoryview (it cannot be pickled); ``__setstate__`` makes it again."""
        state = self.__dict__.copy()
        del state["_grid"]
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._grid = memoryview(self.cells)

    def restore(self, snapshot: tuple) -> None:
        """:meth:`place` of a ``(positions, done)`` pair."""
        self.place(*snapshot)

    def move(self, i: int, action: int) -> tuple[int, float]:
        """Apply robot ``i``'s action; return ``(outcome, reward)`` (MOVED, BLOCKED or DELIVERED).

        ``action`` must be one of the layout's actions (0..3, and 4 with the
        wait action) and robot ``i`` not done: the callers check. The move is
        :meth:`Layout.outcome` on this state, then applied; a delivery under
        lifelong tasks draws the robot's next delivery point
        (:func:`warehouse_env.draws.next_task`) instead of finishing it.
        """
        here = self.positions[i]
        layout, cells = self.layout, self._grid
        there, outcome, reward = layout.outcome(i, here, action, cells, self.goals[i])
        self.moves[i] += 1
        self.returns[i] += reward
        if outcome == BLOCKED:
            self.collisions[i] += 1
            return outcome, reward
        p = layout.pad
        cells[here[0] + p, here[1] + p] = EMPTY
        self.positions[i] = there
        if outcome == DELIVERED:
            self.deliveries[i] += 1
            if self.lifelong:  # a new delivery point at once: later robots of this cycle see it
                self.goals[i], self.draws[i] = next_task(self.task_key, i, self.draws[i], layout.tasks, self.goals)
                cells[there[0] + p, there[1] + p] = ROBOT
                return outcome, reward
            self.done[i] = True
            self.delivered_cycle[i] = self.cycle + 1
            self._arrived = True
            if layout.remove_finished:
                return outcome, reward
        cells[there[0] + p, there[1] + p] = ROBOT
        return outcome, reward

    @property
    def agent(self) -> int:
        """The robot whose turn it is (-1 once no robot acts)."""
        return self.order[self.turn] if self.order else -1

    def play_turn(self, action: int) -> tuple[float, list[int] | None]:
        """The robot whose turn it is takes ``action`` (ignored if it is done); the turn passes on.

        Returns ``(reward, ending)``: the move's reward (0 for a done robot)
        and, when this turn closed the cycle, the robots whose episode ends
        there (see :meth:`close_cycle`), else None.
        """
        i = self.order[self.turn]
        reward = 0.0 if self.done[i] else self.move(i, action)[1]
        self.turn += 1
        if self.turn < len(self.order):
            return reward, None
        return reward, self.close_cycle()

    def play_cycle(self, actions: Sequence[int]) -> tuple[list[float], list[int]]:
        """A whole cycle: ``actions[k]`` for robot ``order[k]`` (ignored where it is done), then :meth:`close_cycle`.

        Returns the rewards, aligned with ``actions`` (0 for a done robot),
        and the robots whose episode ends. Call it at the start of a cycle.
        """
        done, move = self.done, self.move
        rewards = []
        for i, action in zip(self.order, actions):
            rewards.append(0.0 if done[i] else move(i, action)[1])
        return rewards, self.close_cycle()

    def close_cycle(self) -> list[int]:
        """End the cycle; return the robots whose episode ends now, in turn order, and drop them from ``order``.

        A robot that delivered ends (with ``fixed_agents``: every robot once
        all have delivered); after ``max_cycles`` cycles every acting robot
        ends. An ending robot is terminated if done, else truncated.
        """
        self.cycle += 1
        self.turn = 0
        truncate = self.cycle >= self.max_cycles
        if not (truncate or self._arrived):
            return []
        self._arrived = False
        done, order = self.done, self.order
        if self.fixed_agents:
            ending = list(order) if truncate or all(done) else []
        else:
            ending = [i for i in order if truncate or done[i]]
        if ending:
            self.order = [i for i in order if i not in ending]
        return ending

    def on_grid(self, i: int) -> bool:
        """Whether robot ``i`` occupies a cell (False once removed)."""
        return not (self.done[i] and self.layout.remove_finished)

    def occupancy(self) -> np.ndarray:
        """int16 ``(rows, cols)``: 0 free, ``i + 1`` robot ``i``, ``n_robots + 1`` obstacle."""
        grid = np.where(self.layout.obstacles, self.n_robots + 1, 0).astype(np.int16)
        for i, cell in enumerate(self.positions):
            if self.on_grid(i):
                grid[cell] = i + 1
        return grid

    def summary(self, agents: Sequence[str]) -> dict:
        """The episode so far, keyed by ``agents``: :func:`summary_of` this state."""
        return summary_of(agents, self.returns, self.moves, self.collisions, self.done, self.deliveries, self.cycle,
                          self.delivered_cycle)


def summary_of(agents: Sequence[str], returns: Sequence[float], moves: Sequence[int], collisions: Sequence[int],
               done: Sequence[bool], deliveries: Sequence[int], cycle: int, delivered_cycle: Sequence[int]) -> dict:
    """Per-robot return, moves, collisions, delivery and deliveries (keyed by ``agents``); success, makespan,
    sum of costs, throughput: the envs' ``episode_summary()`` (``vector_env``'s too, from its state).

    ``makespan`` is the cycle of the last delivery and ``sum_of_costs`` the
    total moves of all robots; both are None unless every robot delivered
    (never under lifelong tasks, where no robot finishes). ``throughput``
    is all robots' deliveries over the cycles played (0.0 before the
    first cycle), POGEMA's ``avg_throughput``.
    """
    success = all(done)
    return {
        "returns": dict(zip(agents, returns)),
        "moves": dict(zip(agents, moves)),
        "collisions": dict(zip(agents, collisions)),
        "delivered": dict(zip(agents, done)),
        "deliveries": dict(zip(agents, deliveries)),
        "success": success,
        "cycles": cycle,
        "makespan": max(delivered_cycle) if success else None,
        "sum_of_costs": sum(moves) if success else None,
        "throughput": sum(deliveries) / cycle if cycle else 0.0,
    }


def next_mover(done: Sequence[bool], i: int) -> tuple[int, bool]:
    """The robot that moves after robot ``i`` when done robots are skipped, and whether a new cycle starts.

    The turn order of :class:`Warehouse` seen from the moves alone (a done
    robot's turns change nothing): -1 when every robot is done.
    """
    n = len(done)
    for j in range(i + 1, n):
        if not done[j]:
            return j, False
    for j in range(n):
        if not done[j]:
            return j, True
    return -1, True
