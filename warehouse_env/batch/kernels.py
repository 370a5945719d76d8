"""The batch core's hot paths compiled with numba: loops over the warehouses instead of numpy calls.

:func:`step` is a whole ``VectorWarehouse`` call, and with no observations
the batch core's ``play_cycle`` and ``play_turn``: the exact counterpart of
the plain-numpy paths of :mod:`~warehouse_env.batch.rules`,
:mod:`~warehouse_env.batch.observe` and
:class:`~warehouse_env.batch.numpy_calls.NumpyCalls`; :func:`encode` and
:func:`action_masks` those of ``observe``. :mod:`~warehouse_env.batch.compiled`
passes them the :class:`State`'s arrays. Everything compiled lives in this
one file: numba's cache (``cache=True``: next to this file, or under
``NUMBA_CACHE_DIR``; compiled once, then loaded) notices a change only in the
file of the function it caches. The per-robot pieces are inlined
(``inline="always"``); the moves are written out in :func:`step` itself,
since an inlined call passing the ~20 state arrays measured 40% slower.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from warehouse_env.core import EMPTY, OBSTACLE, ROBOT, SELF

PAPER, CHANNELS, LOCAL = 0, 1, 2
MODES = {"paper": PAPER, "channels": CHANNELS, "local": LOCAL}
"""The observation modes' codes."""
U = np.uint64
"""Unsigned indices in the copy loops: numba then skips its negative-index check, 3x to 6x slower there."""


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


@njit(cache=True)
def encode(ks, robots, mode, park, grid, positions, goals, done, rc, pad, rows, cols, width, out):
    """Robot ``robots[j]`` of warehouse ``ks[j]``'s observation into ``out[j, 0]`` (flat, int8 or float32)."""
    for j in range(ks.size):
        if mode == PAPER:
            paper_interior(grid, ks[j], pad, rows, cols, width, out, j, 0)
        observe_one(mode, park, grid, positions, goals, done, rc, ks[j], robots[j], pad, rows, cols, width, out, j, 0)


@njit(cache=True)
def action_masks(ks, robots, positions, walls, deltas, out):
    """int8 ``out[j, 0, a]``: 1 where action ``a`` of robot ``robots[j]`` of warehouse ``ks[j]`` is not into a wall."""
    for j in range(ks.size):
        mask_one(walls, positions, deltas, ks[j], robots[j], out, j, 0)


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


@njit(cache=True)
def step(ks, play, auto_reset, actions, state, rules, outputs, finals):
    """A ``VectorWarehouse`` call in warehouses ``ks``: 0, or 1 (an action not in 0..3), 2 (a cycle under way).

    ``play`` 1 is ``step`` (a cycle, ``actions`` ``(K, N)``), 2 ``step_turn``
    (``(K, 1)``), 0 only the live infos and observations (after a reset, with
    the delivery points). A warehouse whose episode ends gets its final infos
    and, with ``auto_reset``, its reset (else the caller resets it and calls
    again with ``play`` 0). ``rules`` is ``(deltas, rewards and reward_closer,
    params, coordinates)``; ``outputs`` ``(rewards, terminations,
    truncations, active, episode_end, obs, obs_masks, position,
    delivery_point, info_masks, obs as int32 words or empty)``, observations flat: ``(K, N, size)``, or
    ``(K, 1, size)`` for the robot whose turn it is; ``finals`` the
    ``final_*`` infos; empty masks are left out. Before anything changes, the
    actions are checked and, for ``step``, that no cycle is under way. The
    moves, the live infos and the observations are three passes over ``ks``
    (one loop each compiles to faster code than one loop doing all three).
    """
    (turn, grid, positions, goals, distances, done, acting, moves, collisions, returns, delivered_cycle, cycle,
     arrived, walls, spawns, first_goals, deliveries, draws, task_key, tasks, task_count) = state
    deltas, table, params, rc = rules
    remove, max_cycles, fixed_agents, closer = params[0] != 0, params[1], params[2] != 0, table[3]
    mode, park, pad, rows, cols, width = params[3], params[4] != 0, params[5], params[6], params[7], params[8]
    lifelong = params[9] != 0
    (rewards, terminations, truncations, active, episode_end, obs, obs_masks, position, delivery_point, masks,
     words) = outputs
    (final_obs, final_masks, final_return, final_moves, final_collisions, final_delivered, final_success,
     final_cycles, final_makespan, final_sum_of_costs, final_deliveries, final_throughput) = finals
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
            reward = table[np.int64(free) + np.int64(delivered)]
            target = there if free else here
            grid[w, U(here)] = EMPTY
            grid[w, U(target)] = EMPTY if remove and delivered else ROBOT
            positions[w, u] = target
            if distances.shape[0]:
                reward += closer * (distances[w, u, U(here)] - distances[w, u, U(target)]) if free else 0.0
            moves[w, u] += 1
            collisions[w, u] += not free
            deliveries[w, u] += delivered
            returns[w, u] += reward
            rewards[w, u] = reward
            if lifelong:
                if delivered:
                    next_task(task_key, draws, tasks, task_count, goals, w, u, n)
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
                ending = acting[w, u] and (truncate or (all_done if fixed_agents else done[w, u]))
                terminations[w, u] = ending and done[w, u]
                truncations[w, u] = ending and not done[w, u]
                acting[w, u] &= not ending
                if acting[w, u] and over:
                    turn[w] = j
                    over = False
            arrived[w] = False
        episode_end[k] = over
        if not over or not final_obs.shape[0]:
            continue
        observe_warehouse(k, 0, final_obs, words[:0], final_masks, mode, park, grid, positions, goals, done, walls, deltas, rc,
                          pad, rows, cols, width)
        success, makespan, cost, delivered_total = True, 0, 0, 0
        for i in range(n):
            final_return[k, i], final_moves[k, i] = returns[k, i], moves[k, i]
            final_collisions[k, i], final_delivered[k, i] = collisions[k, i], done[k, i]
            final_deliveries[k, i] = deliveries[k, i]
            success &= done[k, i]
            makespan, cost = max(makespan, delivered_cycle[k, i]), cost + moves[k, i]
            delivered_total += deliveries[k, i]
        final_success[k], final_cycles[k] = success, cycle[k]
        final_makespan[k], final_sum_of_costs[k] = (makespan, cost) if success else (-1, -1)
        final_throughput[k] = delivered_total / max(cycle[k], 1)
        if auto_reset:
            for cell in range(grid.shape[1]):
                grid[k, cell] = OBSTACLE if walls[k, cell] else EMPTY
            for i in range(n):
                grid[k, spawns[k, i]] = ROBOT
                positions[k, i], acting[k, i], done[k, i] = spawns[k, i], True, False
                moves[k, i], collisions[k, i], returns[k, i], delivered_cycle[k, i] = 0, 0, 0.0, 0
                goals[k, i], deliveries[k, i], draws[k, i] = first_goals[k, i], 0, 0
            if lifelong:  # draws.next_key
                task_key[k] = mix(task_key[k] + GOLDEN)
            cycle[k], turn[k], arrived[k] = 0, 0, False
    if not obs.shape[0]:
        return 0
    for k in ks:
        for i in range(n):
            here = positions[U(k), U(i)]
            position[U(k), U(i), 0], position[U(k), U(i), 1] = rc[U(here), 0], rc[U(here), 1]
            if lifelong:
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
