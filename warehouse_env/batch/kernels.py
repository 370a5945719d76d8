"""The batch core's hot paths compiled with numba: one loop over the warehouses instead of numpy calls.

Each kernel is the exact counterpart of a plain-numpy path of
:mod:`~warehouse_env.batch.rules` or :mod:`~warehouse_env.batch.observe`,
which call them when :attr:`Rules.backend` is ``"numba"``; the arrays are
the :class:`State`'s, passed one by one (``distances`` is an empty
``(0, 0, 0)`` array without ``reward_closer``). Compiled on first call and
cached on disk (``cache=True``: next to this file, or under
``NUMBA_CACHE_DIR``), so a user waits for the compiler once.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from warehouse_env.core import EMPTY, OBSTACLE, ROBOT, SELF


def play(rules, state, actions, rewards, terminations, truncations, whole_cycle: bool):
    """``play_cycle`` (``actions`` ``(K, N)``) or ``play_turn`` (``(K, 1)``) through :func:`_play`."""
    config = rules.config
    over = np.empty(state.turn.shape, dtype=bool)
    _play(actions.astype(np.intp, copy=False), whole_cycle, rewards, terminations, truncations, over, state.turn,
          state.grid, state.positions, state.goals, _NO_DISTANCES if state.distances is None else state.distances,
          state.done, state.acting, state.moves, state.collisions, state.returns, state.delivered_cycle,
          state.cycle, state.arrived, rules.deltas, rules.rewards, config.finished == "remove",
          float(config.reward_closer), config.max_cycles, config.fixed_agents)
    return np.flatnonzero(over)


_NO_DISTANCES = np.zeros((0, 0, 0), dtype=np.int32)


@njit(cache=True)
def _play(actions, whole_cycle, rewards, terminations, truncations, over, turn, grid, positions, goals, distances,
          done, acting, moves, collisions, returns, delivered_cycle, cycle, arrived, deltas, table, remove, closer,
          max_cycles, fixed_agents):
    """A cycle (``whole_cycle``) or a turn (robot ``turn[k]``'s action in ``actions[k, 0]``) in every warehouse.

    Each acting robot not done moves as the numpy ``move`` does; a cycle
    always closes, a turn passes to the next acting robot or closes the
    cycle, as ``close_cycle`` does (``over[k]``: no robot acting is left).
    One loop, no helper calls: a call passing the arrays costs more than the
    move itself.
    """
    n = acting.shape[1]
    for k in range(actions.shape[0]):
        rewards[k, :] = 0.0
        terminations[k, :] = False
        truncations[k, :] = False
        over[k] = False
        first = 0 if whole_cycle else turn[k]
        for i in range(first, first + actions.shape[1]):
            if not acting[k, i] or done[k, i]:
                continue
            here = positions[k, i]
            there = here + deltas[actions[k, i - first]]
            free = grid[k, there] == EMPTY
            delivered = free and there == goals[k, i]
            reward = table[np.int64(free) + np.int64(delivered)]
            target = there if free else here
            grid[k, here] = EMPTY
            grid[k, target] = EMPTY if remove and delivered else ROBOT
            positions[k, i] = target
            if distances.shape[0]:
                reward += closer * (distances[k, i, here] - distances[k, i, target]) if free else 0.0
            moves[k, i] += 1
            collisions[k, i] += not free
            done[k, i] = delivered
            delivered_cycle[k, i] = cycle[k] + 1 if delivered else 0
            arrived[k] |= delivered
            returns[k, i] += reward
            rewards[k, i] = reward
        passed = False
        for i in range(n if whole_cycle else first + 1, n):
            if acting[k, i]:
                turn[k] = i
                passed = True
                break
        if passed:
            continue
        cycle[k] += 1
        truncate = cycle[k] >= max_cycles
        all_done = True
        for i in range(n):
            all_done &= done[k, i]
        over[k] = True
        turn[k] = 0
        for i in range(n):
            ending = acting[k, i] and (truncate or (all_done if fixed_agents else done[k, i]))
            terminations[k, i] = ending and done[k, i]
            truncations[k, i] = ending and not done[k, i]
            acting[k, i] &= not ending
            if acting[k, i] and over[k]:
                turn[k] = i
                over[k] = False
        arrived[k] = False


@njit(cache=True)
def encode_paper(ks, robots, positions, grid, pad, rows, cols, width, out):
    """The report's matrix of robot ``robots[j]`` of warehouse ``ks[j]`` into ``out[j * rows * cols:]`` (int8).

    A warehouse's interior is gathered once into a buffer for its run of
    consecutive robots, then copied whole; ``out`` is 1-D and ``grid`` read
    through ``.flat``, which measured twice as fast as 2-D indexing here.
    """
    size, cells = rows * cols, grid.shape[1]
    interior = np.empty(size, dtype=np.int8)
    last = -1
    for j in range(ks.size):
        k = ks[j]
        if k != last:
            for r in range(rows):
                start = k * cells + (r + pad) * width + pad
                for c in range(cols):
                    interior[r * cols + c] = grid.flat[start + c]
            last = k
        for c in range(size):
            out[j * size + c] = interior[c]
        row, col = divmod(positions[k, robots[j]], width)
        out[j * size + (row - pad) * cols + col - pad] = SELF


@njit(cache=True)
def encode_channels(ks, robots, positions, goals, done, park, grid, pad, rows, cols, width, out):
    """The four planes (obstacles, the robot, other robots, its goal) into ``out[j]`` (flat, float32)."""
    plane = rows * cols
    for j in range(ks.size):
        k, i = ks[j], robots[j]
        for r in range(rows):
            start = (r + pad) * width + pad
            for c in range(cols):
                code = grid[k, start + c]
                out[j, r * cols + c] = code == OBSTACLE
                out[j, plane + r * cols + c] = 0.0
                out[j, 2 * plane + r * cols + c] = code == ROBOT
                out[j, 3 * plane + r * cols + c] = 0.0
        row, col = divmod(positions[k, i], width)
        cell = (row - pad) * cols + col - pad
        out[j, plane + cell] = 1.0
        if park or not done[k, i]:
            out[j, 2 * plane + cell] = 0.0
        row, col = divmod(goals[k, i], width)
        out[j, 3 * plane + (row - pad) * cols + col - pad] = 1.0


@njit(cache=True)
def encode_local(ks, robots, positions, goals, done, park, grid, pad, width, out):
    """The window of radius ``pad`` (blocked, other robots, goal clipped onto it) into ``out[j]`` (flat, float32)."""
    side = 2 * pad + 1
    area = side * side
    for j in range(ks.size):
        k, i = ks[j], robots[j]
        corner = positions[k, i] - pad * width - pad
        for r in range(side):
            for c in range(side):
                code = grid[k, corner + r * width + c]
                out[j, r * side + c] = code == OBSTACLE
                out[j, area + r * side + c] = code == ROBOT
                out[j, 2 * area + r * side + c] = 0.0
        if park or not done[k, i]:
            out[j, area + pad * side + pad] = 0.0
        row, col = divmod(positions[k, i], width)
        goal_row, goal_col = divmod(goals[k, i], width)
        dr = min(max(goal_row - row, -pad), pad) + pad
        dc = min(max(goal_col - col, -pad), pad) + pad
        out[j, 2 * area + dr * side + dc] = 1.0


@njit(cache=True)
def action_masks(ks, robots, positions, walls, deltas, out):
    """int8 ``out[j, a]``: 1 where action ``a`` of robot ``robots[j]`` of warehouse ``ks[j]`` is not into a wall."""
    for j in range(ks.size):
        here = positions[ks[j], robots[j]]
        for a in range(deltas.size):
            out[j, a] = not walls[ks[j], here + deltas[a]]
