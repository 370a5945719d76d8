"""The batch core's rules compiled with numba: the core's moves, cycles, resets, draws, observations and
summaries over K warehouses, one loop each.

:func:`step` is a whole ``VectorWarehouse`` call (a cycle or a turn in every
warehouse, the final infos and auto-resets of the episodes that end, the
live infos and every observation); :func:`reset` starts episodes. They are
the second execution of the rules of :mod:`warehouse_env.core` (the first,
in plain Python for one warehouse, is what the envs run and what the
equivalence tests hold this one to), over the same state
(:class:`~warehouse_env.batch.state.State`, taken whole as a NamedTuple).
:mod:`~warehouse_env.batch.compiled` calls them. Everything compiled lives
in this one file: numba's cache (``cache=True``: next to this file, or under
``NUMBA_CACHE_DIR``; compiled once, then loaded) notices a change only in
the file of the function it caches. The per-robot pieces are inlined
(``inline="always"``); the moves are written out in :func:`step` itself.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from warehouse_env.core import BLOCKED, DELIVERED, EMPTY, MOVED, OBSTACLE, ROBOT, SELF

PAPER, CHANNELS, LOCAL = 0, 1, 2
MODES = {"paper": PAPER, "channels": CHANNELS, "local": LOCAL}
"""The observation modes' codes."""
U = np.uint64
"""Unsigned indices in the copy loops: numba then skips its negative-index check, 3x to 6x slower there."""
LAYOUTS = {
    "State": ("walls", "spawns", "first_goals", "distances", "tasks", "task_count", "task_key", "draws", "goals",
              "deliveries", "grid", "positions", "done", "acting", "moves", "collisions", "returns",
              "delivered_cycle", "cycle", "turn", "arrived"),
    "Params": ("deltas", "rewards", "rc", "closer", "max_cycles", "remove", "fixed_agents", "lifelong", "mode", "park",
               "pad", "rows", "cols", "width"),
    "Outputs": ("rewards", "terminations", "truncations", "active", "episode_end", "obs", "obs_masks", "position",
                "delivery_point", "masks", "words"),
    "Finals": ("obs", "masks", "ret", "moves", "collisions", "delivered", "deliveries", "success", "cycles",
               "makespan", "sum_of_costs", "throughput"),
}
"""The fields of the NamedTuples the kernels take, in order; :mod:`~warehouse_env.batch.compiled` checks them at
import. numba's cache keys a kernel on its arguments' types, which name a NamedTuple's class but not its fields,
so a change of fields must change this file too (numba then compiles the kernels again)."""


@njit(inline="always")
def observe_one(mode, park, grid, positions, goals, done, rc, k, i, pad, rows, cols, width, out, a, b):
    """Robot ``i`` of warehouse ``k``'s observation into the flat ``out[a, b]`` (``observe.encode``'s encodings).

    ``rc`` int ``(cells, 2)``: the ``(row, col)`` of each padded cell
    (:func:`coordinates`). ``"paper"`` is written over the warehouse's
    interior already in ``out`` (:func:`paper_interior`): only the robot's
    cell changes.
    """
    here = positions[k, i]
    if mode == PAPER:
        out[U(a), U(b), U(rc[here, 0] * cols + rc[here, 1])] = SELF
        return
    if mode == CHANNELS:
        plane = rows * cols
        for r in range(rows):
            start = (r + pad) * width + pad
            for c in range(cols):
                code = grid[U(k), U(start + c)]
                out[U(a), U(b), U(r * cols + c)] = code == OBSTACLE
                out[U(a), U(b), U(plane + r * cols + c)] = 0.0
                out[U(a), U(b), U(2 * plane + r * cols + c)] = code == ROBOT
                out[U(a), U(b), U(3 * plane + r * cols + c)] = 0.0
        cell = rc[here, 0] * cols + rc[here, 1]  # what the loops do not use is read after them: 2x faster loops
        out[a, b, plane + cell] = 1.0
        if park | (not done[k, i]):  # "or" (a branch) here made the loops above 2.4x slower
            out[a, b, 2 * plane + cell] = 0.0
        goal = goals[k, i]
        out[a, b, 3 * plane + rc[goal, 0] * cols + rc[goal, 1]] = 1.0
        return
    side = 2 * pad + 1
    area = side * side
    corner = here - pad * width - pad
    for r in range(side):
        for c in range(side):
            code = grid[U(k), U(corner + r * width + c)]
            out[U(a), U(b), U(r * side + c)] = code == OBSTACLE
            out[U(a), U(b), U(area + r * side + c)] = code == ROBOT
            out[U(a), U(b), U(2 * area + r * side + c)] = 0.0
    if park | (not done[k, i]):  # "or" (a branch) here made the loops above 2.4x slower
        out[a, b, area + pad * side + pad] = 0.0
    goal = goals[k, i]
    dr = min(max(rc[goal, 0] - rc[here, 0], -pad), pad) + pad
    dc = min(max(rc[goal, 1] - rc[here, 1], -pad), pad) + pad
    out[a, b, 2 * area + dr * side + dc] = 1.0


M64 = np.uint64(0xFFFFFFFFFFFFFFFF)
GOLDEN = np.uint64(0x9E3779B97F4A7C15)
"""The constants of :mod:`warehouse_env.draws`, as numba's wrapping uint64."""


@njit(inline="always")
def mix(x):
    """:func:`warehouse_env.draws.mix` on a uint64."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(inline="always")
def draw(key, robot, number, choices):
    """:func:`warehouse_env.draws.draw`: an index in ``range(choices)``."""
    h = mix(mix(key + np.uint64(robot + 1) * GOLDEN) + np.uint64(number) * GOLDEN)
    return np.int64(((h >> np.uint64(32)) * np.uint64(choices)) >> np.uint64(32))


@njit(inline="always")
def next_task(task_key, draws, tasks, task_count, goals, w, u, n):
    """:func:`warehouse_env.draws.next_task` for robot ``u`` of warehouse ``w``: its goal and draw number change."""
    number = draws[w, u]
    while True:
        cell = tasks[w, U(draw(task_key[w], u, number, task_count[w]))]
        number += 1
        taken = False
        for j in range(n):
            taken |= goals[w, U(j)] == cell
        if not taken:
            break
    goals[w, u], draws[w, u] = cell, number


@njit(inline="always")
def paper_interior(grid, k, pad, rows, cols, width, out, a, b):
    """Warehouse ``k``'s grid without its border into the flat ``out[a, b]`` (``"paper"`` before the robot's cell)."""
    for r in range(rows):
        start = (r + pad) * width + pad
        for c in range(cols):
            out[U(a), U(b), U(r * cols + c)] = grid[U(k), U(start + c)]


@njit(inline="always")
def mask_one(walls, positions, deltas, k, i, out, a, b):
    """``out[a, b, action]``: 1 where ``action`` of robot ``i`` of warehouse ``k`` is not into a wall."""
    here = positions[k, i]
    for action in range(deltas.size):
        out[U(a), U(b), U(action)] = not walls[U(k), U(here + deltas[action])]


@njit(inline="always")
def observe_warehouse(k, first, out, words, masks, mode, park, grid, positions, goals, done, walls, deltas, rc, pad,
                      rows, cols, width):
    """Robots ``first..`` of warehouse ``k`` into ``out[k, j]`` (flat) and their masks into ``masks[k, j]`` (if any).

    ``"paper"`` copies the first robot's grid to the others, as int32 words
    through ``words`` (``out`` viewed as int32, or empty: bytes) where each
    observation is whole words, 2.5x faster.
    """
    if mode == PAPER:
        paper_interior(grid, k, pad, rows, cols, width, out, k, 0)
        for j in range(1, out.shape[1]):
            if words.shape[0]:
                for c in range(words.shape[2]):
                    words[U(k), U(j), U(c)] = words[U(k), 0, U(c)]
            else:
                for c in range(out.shape[2]):
                    out[U(k), U(j), U(c)] = out[U(k), 0, U(c)]
    for j in range(out.shape[1]):
        observe_one(mode, park, grid, positions, goals, done, rc, k, first + j, pad, rows, cols, width, out, k, j)
        if masks.shape[0]:
            mask_one(walls, positions, deltas, k, first + j, masks, k, j)


@njit(inline="always")
def reset_warehouse(k, s, advance_key):
    """Warehouse ``k`` of the state ``s`` starts an episode (the core's ``Warehouse.reset``): every robot on its
    spawn with its first delivery point, counters zeroed; with ``advance_key``, the next task key
    (:func:`warehouse_env.draws.next_key`)."""
    for cell in range(s.grid.shape[1]):
        s.grid[k, cell] = OBSTACLE if s.walls[k, cell] else EMPTY
    for i in range(s.positions.shape[1]):
        s.grid[k, s.spawns[k, i]] = ROBOT
        s.positions[k, i], s.acting[k, i], s.done[k, i] = s.spawns[k, i], True, False
        s.moves[k, i], s.collisions[k, i], s.returns[k, i], s.delivered_cycle[k, i] = 0, 0, 0.0, 0
        s.goals[k, i], s.deliveries[k, i], s.draws[k, i] = s.first_goals[k, i], 0, 0
    if advance_key:
        s.task_key[k] = mix(s.task_key[k] + GOLDEN)
    s.cycle[k], s.turn[k], s.arrived[k] = 0, 0, False


@njit(cache=True)
def reset(ks, s, advance_key):
    """:func:`reset_warehouse` of warehouses ``ks``."""
    for k in ks:
        reset_warehouse(k, s, advance_key)


@njit(cache=True)
def step(ks, play, auto_reset, actions, s, r, o, f):
    """A ``VectorWarehouse`` call in warehouses ``ks``: 0, or 1 (an action out of range), 2 (a cycle under way).

    ``play`` 1 is ``step`` (a cycle, ``actions`` ``(K, N)``), 2 ``step_turn``
    (``(K, 1)``), 0 only the live infos and observations (after a reset, with
    the delivery points). A warehouse whose episode ends gets its final infos
    and, with ``auto_reset``, its reset (else the caller resets it and calls
    again with ``play`` 0). ``s`` is the :class:`~warehouse_env.batch.state.State`,
    ``r`` the config's :class:`~warehouse_env.batch.compiled.Params`, ``o``
    the :class:`~warehouse_env.batch.compiled.Outputs` (observations flat:
    ``(K, N, size)``, or ``(K, 1, size)`` for the robot whose turn it is) and
    ``f`` the :class:`~warehouse_env.batch.compiled.Finals`; empty masks are
    left out. Before anything changes, the actions are checked and, for
    ``step``, that no cycle is under way. The moves, the live infos and the
    observations are three passes over ``ks`` (one loop each compiles to
    faster code than one loop doing all three).
    """
    turn, grid, positions, goals, distances, done, acting = s.turn, s.grid, s.positions, s.goals, s.distances, \
        s.done, s.acting
    moves, collisions, returns, delivered_cycle, cycle, arrived = s.moves, s.collisions, s.returns, \
        s.delivered_cycle, s.cycle, s.arrived
    walls, deltas, rc, closer, max_cycles = s.walls, r.deltas, r.rc, r.closer, r.max_cycles
    mode, park, pad, rows, cols, width = r.mode, r.park, r.pad, r.rows, r.cols, r.width
    rewards, terminations, truncations, active, episode_end = o.rewards, o.terminations, o.truncations, o.active, \
        o.episode_end
    obs, obs_masks, position, delivery_point, masks, words = o.obs, o.obs_masks, o.position, o.delivery_point, \
        o.masks, o.words
    n = acting.shape[1]
    if play:
        flat, bad = actions.reshape(-1), False
        for x in range(flat.size):
            bad |= U(flat[U(x)]) >= U(deltas.size)  # negative actions too, as unsigned
        if bad:
            return 1
    if play == 1:
        for k in ks:
            first = 0
            for j in range(n):
                if acting[U(k), U(j)]:
                    first = j
                    break
            if turn[U(k)] != first:
                return 2
    for k in ks:
        w = U(k)
        if not play:
            for j in range(n):
                goal = goals[w, U(j)]
                delivery_point[w, U(j), 0], delivery_point[w, U(j), 1] = rc[goal, 0], rc[goal, 1]
            continue
        for j in range(n):
            u = U(j)
            if active.shape[0]:
                active[w, u] = acting[w, u]
            rewards[w, u], terminations[w, u], truncations[w, u] = 0.0, False, False
        first = 0 if play == 1 else turn[w]
        for j in range(first, first + actions.shape[1]):
            u = U(j)
            if not acting[w, u] or done[w, u]:
                continue
            here = positions[w, u]
            there = here + deltas[U(actions[w, U(j - first)])]
            free = grid[w, U(there)] == EMPTY or there == here  # there == here: the wait action
            delivered = free and there == goals[w, u]
            reward = r.rewards[(DELIVERED if delivered else MOVED) if free else BLOCKED]
            target = there if free else here
            grid[w, U(here)] = EMPTY
            grid[w, U(target)] = EMPTY if r.remove and delivered else ROBOT
            positions[w, u] = target
            if distances.shape[0]:
                reward += closer * (distances[w, u, U(here)] - distances[w, u, U(target)]) if free else 0.0
            moves[w, u] += 1
            collisions[w, u] += not free
            s.deliveries[w, u] += delivered
            returns[w, u] += reward
            rewards[w, u] = reward
            if r.lifelong:
                if delivered:
                    next_task(s.task_key, s.draws, s.tasks, s.task_count, goals, w, u, n)
                continue
            done[w, u] = delivered
            delivered_cycle[w, u] = cycle[w] + 1 if delivered else 0
            arrived[w] |= delivered
        over = True
        for j in range(n if play == 1 else first + 1, n):
            if acting[w, U(j)]:
                turn[w] = j
                over = False
                break
        if over:  # the cycle closes
            cycle[w] += 1
            truncate = cycle[w] >= max_cycles
            all_done = True
            for j in range(n):
                all_done &= done[w, U(j)]
            turn[w] = 0
            for j in range(n):
                u = U(j)
                ending = acting[w, u] and (truncate or (all_done if r.fixed_agents else done[w, u]))
                terminations[w, u] = ending and done[w, u]
                truncations[w, u] = ending and not done[w, u]
                acting[w, u] &= not ending
                if acting[w, u] and over:
                    turn[w] = j
                    over = False
            arrived[w] = False
        episode_end[k] = over
        if not over:
            continue
        if f.obs.shape[0]:  # the final infos (left out by compiled.bare); the reset does not depend on them
            observe_warehouse(k, 0, f.obs, words[:0], f.masks, mode, park, grid, positions, goals, done, walls, deltas, rc,
                              pad, rows, cols, width)
            success, makespan, cost, delivered = True, 0, 0, 0
            for i in range(n):
                f.ret[k, i], f.moves[k, i], f.collisions[k, i] = returns[k, i], moves[k, i], collisions[k, i]
                f.delivered[k, i], f.deliveries[k, i] = done[k, i], s.deliveries[k, i]
                success &= done[k, i]
                makespan, cost = max(makespan, delivered_cycle[k, i]), cost + moves[k, i]
                delivered += s.deliveries[k, i]
            f.success[k], f.cycles[k] = success, cycle[k]
            f.makespan[k], f.sum_of_costs[k] = (makespan, cost) if success else (-1, -1)
            f.throughput[k] = delivered / max(cycle[k], 1)
        if auto_reset:
            reset_warehouse(k, s, r.lifelong)
    if not obs.shape[0]:
        return 0
    for k in ks:
        for i in range(n):
            here = positions[U(k), U(i)]
            position[U(k), U(i), 0], position[U(k), U(i), 1] = rc[U(here), 0], rc[U(here), 1]
            if r.lifelong:
                goal = goals[U(k), U(i)]
                delivery_point[U(k), U(i), 0], delivery_point[U(k), U(i), 1] = rc[U(goal), 0], rc[U(goal), 1]
            if masks.shape[0]:
                mask_one(walls, positions, deltas, k, i, masks, k, i)
    turn_only = obs.shape[1] != n
    if mode == PAPER:
        for k in ks:
            observe_warehouse(k, turn[k] if turn_only else 0, obs, words, obs_masks, PAPER, park, grid, positions, goals,
                              done, walls, deltas, rc, pad, rows, cols, width)
    else:
        for k in ks:
            observe_warehouse(k, turn[k] if turn_only else 0, obs, words, obs_masks, mode, park, grid, positions, goals,
                              done, walls, deltas, rc, pad, rows, cols, width)
    return 0
