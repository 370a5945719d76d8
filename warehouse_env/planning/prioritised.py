"""Prioritised planning, adapted to turn-by-turn moves: one robot at a time over (cycle, cell).

Robots are planned in a priority order, each by A* over (cycle, cell) against
the planned robots' fixed moves, never standing where a planned robot is
about to move nor parking on its path. Each move's outcome is the core's
(:meth:`warehouse_env.core.Layout.outcome` on the occupancy of the planned
robots at that cycle). Achievable, no optimality claim.
"""

from __future__ import annotations

import heapq
import itertools
import math
from bisect import bisect_right
from collections import defaultdict

from warehouse_env.core import DELIVERED, N_ACTIONS, Warehouse
from warehouse_env.planning.problem import Problem

MAX_ORDERS = 24
"""Prioritised planning tries every priority order when there are at most this many."""


def priority_orders(problem: Problem) -> list[tuple[int, ...]]:
    """The priority orders prioritised planning tries (see :func:`feasible_plan`)."""
    robots = range(problem.n)
    if math.factorial(problem.n) <= MAX_ORDERS:
        return list(itertools.permutations(robots))
    trip = [problem.static[j][problem.spawn_cells[j]] for j in robots]
    orders = [
        tuple(robots), tuple(reversed(robots)),
        tuple(sorted(robots, key=lambda j: (-trip[j], j))), tuple(sorted(robots, key=lambda j: (trip[j], j))),
    ]
    return list(dict.fromkeys(orders))


def prioritized(problem: Problem, order) -> tuple[dict | None, float, int]:
    """Plan robots in ``order``: ``({robot: (actions, cells, delivered)}, objective, nodes)``.

    The objective is the sum of the robots' search costs; the plan is None
    (objective inf) when some robot finds no plan.
    """
    planned: dict[int, tuple[list[int], list[int], bool]] = {}
    entries: dict[int, list[int]] = defaultdict(list)
    nodes, objective = 0, 0
    for i in order:
        result, cost, expanded = _plan_one(problem, i, planned, entries)
        nodes += expanded
        if result is None:
            return None, math.inf, nodes
        planned[i] = result
        objective += cost
        actions, cells, _ = result
        for c in range(len(actions)):
            if cells[c + 1] != cells[c]:
                entries[cells[c + 1]].append(c * problem.n + i)
        for ticks in entries.values():
            ticks.sort()
    return planned, objective, nodes


def _plan_one(problem: Problem, i: int, planned: dict, entries: dict):
    """A* for robot ``i`` over (cycle, cell) among the planned robots' fixed moves.

    Returns ``((actions, cells, delivered), cost, nodes)``, or ``(None, inf, nodes)``.
    """
    n, horizon, cols = problem.n, problem.horizon, problem.cols
    members = sorted([*planned, i])
    local = members.index(i)
    world = Warehouse(
        problem.obstacles, [problem.config.spawns[j] for j in members], [problem.config.goals[j] for j in members],
        rewards=(problem.config.reward_move, problem.config.reward_blocked, problem.config.reward_delivered),
        remove_finished=not problem.park,
    )
    layout = world.layout

    def others_at(c: int):
        """Cells and delivered flags of the planned robots when robot i makes its move of cycle c."""
        positions, done = [], []
        for j in members:
            if j == i:
                positions.append(None)
                done.append(False)
                continue
            _, cells, delivered = planned[j]
            k = min(c + 1 if j < i else c, len(cells) - 1)
            positions.append(problem.cells_rc[cells[k]])
            done.append(delivered and k == len(cells) - 1)
        return positions, done

    def entered(cell: int, after: int, before: float) -> bool:
        """Whether a planned robot enters ``cell`` at a tick strictly between ``after`` and ``before``."""
        ticks = entries.get(cell)
        if not ticks:
            return False
        k = bisect_right(ticks, after)
        return k < len(ticks) and ticks[k] < before

    last_entry = max((ticks[-1] for ticks in entries.values() if ticks), default=-1)
    parked = sum(1 << j for j, (_, _, delivered) in planned.items() if delivered)
    settled = problem.distances(parked)[i]

    def heuristic(c: int, cell: int):
        """Static distances while planned robots still move, then with the parked ones as walls."""
        d = problem.static[i][cell] if c * n + i <= last_entry else settled[cell]
        left = horizon - c
        give_up = problem.bonus + left * problem.min_cost
        return min(d * problem.min_cost, give_up) if 0 <= d <= left else give_up

    spawn = problem.spawn_cells[i]
    if entered(spawn, -1, i):
        return None, math.inf, 0
    start = (0, spawn)
    g_of = {(start, False): 0}
    parent = {(start, False): None}
    closed = set()
    counter = itertools.count()
    h0 = heuristic(0, spawn)
    heap = [(h0, h0, 0, start, False)]
    expanded = 0
    snapshots: dict[int, tuple] = {}
    while heap:
        f, h, _, key, final = heapq.heappop(heap)
        if final:
            return _single_path(parent, key, final), f, expanded
        if key in closed:
            continue
        closed.add(key)
        expanded += 1
        c, cell = key
        g = f - h
        if c not in snapshots:
            snapshots[c] = others_at(c)
        positions, done = snapshots[c]
        positions = list(positions)
        positions[local] = problem.cells_rc[cell]
        tick = c * n + i
        world.place(positions, done)
        occupied, here = world.cells, positions[local]
        for action in range(N_ACTIONS):
            (r, cc), outcome, reward = layout.outcome(local, here, action, occupied, layout.goals[local])
            new_cell = r * cols + cc
            delivered = outcome == DELIVERED
            cost = problem.cost(-reward) + (problem.bonus if delivered else 0)
            if delivered:
                if problem.park and entered(new_cell, tick, math.inf):
                    continue
                new_key, new_h, end = (c + 1, new_cell), 0, "delivered"
            else:
                if entered(new_cell, tick, tick + n):
                    continue
                new_key = (c + 1, new_cell)
                if c + 1 == horizon:
                    new_h, end = problem.penalty(i, new_cell), "truncated"
                else:
                    new_h, end = heuristic(c + 1, new_cell), False
            if new_key in closed and not end:
                continue
            new_g = g + cost
            if new_g >= g_of.get((new_key, end), math.inf):
                continue
            g_of[(new_key, end)] = new_g
            parent[(new_key, end)] = ((key, False), action)
            heapq.heappush(heap, (new_g + new_h, new_h, -next(counter), new_key, end))
    return None, math.inf, expanded


def _single_path(parent: dict, key, end) -> tuple[list[int], list[int], bool]:
    actions, cells = [], [key[1]]
    node = (key, end)
    while parent[node] is not None:
        node, action = parent[node]
        actions.append(action)
        cells.append(node[0][1])
    return actions[::-1], cells[::-1], end == "delivered"


def interleave(problem: Problem, moves: dict) -> tuple[list[int], list[int]]:
    """Per-robot action lists merged into AEC turn order (finished robots skipped)."""
    actions, agents = [], []
    longest = max(len(acts) for acts, _, _ in moves.values())
    for c in range(longest):
        for j in range(problem.n):
            acts = moves[j][0]
            if c < len(acts):
                actions.append(acts[c])
                agents.append(j)
    return actions, agents
