"""Exact search over joint states: A* on the core's states and successor function.

A joint state is every robot's cell, the delivered flags and whose move it is
(and, near the horizon, the cycle); one edge is one robot's move, so the
branching factor is 4. Each successor comes from
:meth:`warehouse_env.core.Layout.outcome` on the occupancy the core's
:meth:`~warehouse_env.core.Warehouse.place` builds for the state, and the next
robot to move from :func:`warehouse_env.core.next_mover`: the search changes
no state it expands and never undoes a move.
"""

from __future__ import annotations

import heapq
import itertools
import math

from warehouse_env.core import DELIVERED, N_ACTIONS, next_mover
from warehouse_env.planning.problem import Found, Problem


def search(problem: Problem, budget: int, weight: float = 1) -> Found:
    """A* without time below the truncation cost; over (state, cycle) if that finds nothing.

    ``weight`` > 1 inflates the heuristic (weighted A*): faster, no longer optimal.
    """
    ceiling = problem.horizon * problem.min_cost
    found = _astar(problem, budget, timed=False, ceiling=ceiling, weight=weight) if ceiling > 0 else None
    if found is not None and (found.actions is not None or not found.exhausted):
        return found
    used = 0 if found is None else found.nodes
    timed = _astar(problem, budget - used, timed=True, ceiling=math.inf, weight=weight)
    timed.nodes += used
    return timed

def heuristic(problem: Problem, cells, mask: int, i: int, t: int, timed: bool):
    """Admissible, consistent cost-to-go; None when some robot can no longer deliver (untimed)."""
    dist = problem.distances(mask)
    total = 0
    for j in range(problem.n):
        if mask >> j & 1:
            continue
        d = dist[j][cells[j]]
        if not timed:
            if d < 0:
                return None
            total += d * problem.min_cost
            continue
        if t == problem.horizon:
            total += problem.penalty(j, cells[j])
            continue
        left = problem.horizon - t - (1 if j < i else 0)
        give_up = problem.bonus + left * problem.min_cost
        total += min(d * problem.min_cost, give_up) if 0 <= d <= left else give_up
    return total

def _astar(problem: Problem, budget: int, *, timed: bool, ceiling, weight: float) -> Found:
    """A* (weighted when ``weight`` > 1); states are packed into single ints to save memory.

    A key packs the cells (``code``), the delivered mask, the robot to act
    (``j``, -1 when all delivered) and, when ``timed``, the cycle ``t``.
    """
    n, base, horizon, cols, rc, world = problem.n, problem.base, problem.horizon, problem.cols, problem.cells_rc, problem.world
    layout = world.layout
    weights = [base**j for j in range(n)]
    masks, turns, times = 1 << n, n + 1, horizon + 1 if timed else 1

    def pack(code: int, mask: int, j: int, t: int) -> int:
        return ((code * masks + mask) * turns + j + 1) * times + t

    start = tuple(problem.spawn_cells)
    start_key = pack(sum(c * w for c, w in zip(start, weights)), 0, 0, 0)
    h0 = heuristic(problem, start, 0, 0, 0, timed)
    if h0 is None or h0 >= ceiling:
        return Found(None, None, math.inf, 0, math.inf if h0 is None else h0, exhausted=True)
    g_of = {start_key: 0}
    parent = {start_key: -1}
    counter = itertools.count()
    heap = [(h0 * weight, h0, 0, 0, start_key)]
    expanded = 0
    while heap:
        f, h, _, g, key = heapq.heappop(heap)
        if g > g_of[key]:
            continue
        rest, t = divmod(key, times)
        rest, i = divmod(rest, turns)
        code, mask = divmod(rest, masks)
        i -= 1
        if i < 0 or (timed and t == horizon):
            actions, agents = _path(parent, key, times, turns)
            return Found(actions, agents, g + h, expanded, g + h)
        if expanded >= budget:
            return Found(None, None, math.inf, expanded, f if weight == 1 else 0)
        expanded += 1
        cells = tuple(code // w % base for w in weights)
        here = rc[cells[i]]
        world.place([rc[k] for k in cells], problem.flags(mask))
        occupied = world.cells
        start_cell, dist_i = cells[i], problem.distances(mask)[i]
        same_turn, same_t = next_mover(problem.flags(mask), i)
        for action in range(N_ACTIONS):
            (r, c), outcome, reward = layout.outcome(i, here, action, occupied, layout.goals[i])
            cell = r * cols + c
            new_code = code + (cell - start_cell) * weights[i]
            new_g = g + problem.cost(-reward)
            if outcome == DELIVERED:
                new_g += problem.bonus
                new_mask = mask | (1 << i)
                j, wraps = next_mover(problem.flags(new_mask), i)
            else:
                new_mask, j, wraps = mask, same_turn, same_t
            new_t = t + 1 if wraps and timed else t
            new_key = pack(new_code, new_mask, j, new_t)
            if new_g >= g_of.get(new_key, math.inf):
                continue
            if j < 0:
                new_h = 0
            elif timed or outcome == DELIVERED:
                new_h = heuristic(problem, cells[:i] + (cell,) + cells[i + 1 :], new_mask, j, new_t, timed)
                if new_h is None:
                    continue
            else:
                new_h = h + (dist_i[cell] - dist_i[start_cell]) * problem.min_cost
            if new_g + new_h >= ceiling:
                continue
            g_of[new_key] = new_g
            parent[new_key] = key * N_ACTIONS + action
            heapq.heappush(heap, (new_g + weight * new_h, new_h, -next(counter), new_g, new_key))
    return Found(None, None, math.inf, expanded, math.inf, exhausted=True)


def _path(parent: dict, key: int, times: int, turns: int) -> tuple[list[int], list[int]]:
    """Actions and acting robots from the start to ``key``."""
    actions, agents = [], []
    while parent[key] >= 0:
        key, action = divmod(parent[key], N_ACTIONS)
        actions.append(action)
        agents.append(key // times % turns - 1)
    return actions[::-1], agents[::-1]
