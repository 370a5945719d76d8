"""The lifelong planner: its moves under the env's one-robot-at-a-time rule, starvation, determinism, errors.

The rule tests give the planner hand-made states; the episode tests play it
through the env (``play_lifelong``) and read the env's own figures.
"""

from __future__ import annotations

import numpy as np
import pytest

import warehouse_env
from warehouse_env import WarehouseConfig, parallel_env
from warehouse_env.core import WAIT
from warehouse_env.planning import LifelongPlanner, first_priorities, play_lifelong

RIGHT, LEFT, UP, DOWN = 0, 1, 2, 3
LIFELONG = {"tasks": "lifelong", "wait_action": True, "observation": "channels"}

WAREHOUSE = """
A . . . . . . . . B
. # # . # # . # # .
. . . . . . . . . .
. # # . # # . # # .
C . . . . . . . . D
. # # . # # . # # .
E . . . . . . . . F
"""
"""Shelves in rows with aisles between, every free cell on a cycle (no dead ends)."""


def crowded(seed: int, **fields) -> WarehouseConfig:
    return WarehouseConfig.random(12, 12, 36, 0.1, seed=seed, max_cycles=128, **{**LIFELONG, **fields})


def plan(obstacles, positions, goals, priorities=None):
    priorities = first_priorities(len(positions)) if priorities is None else priorities
    return LifelongPlanner(np.array(obstacles, dtype=bool)).plan(positions, goals, priorities)[0]


def test_a_robot_follows_only_a_robot_that_moves_before_it():
    corridor = np.zeros((1, 4), dtype=bool)
    # robot_1 behind robot_0: robot_0 moves first, robot_1 follows into its cell.
    assert plan(corridor, [(0, 1), (0, 0)], [(0, 3), (0, 2)]) == [RIGHT, RIGHT]
    # robot_0 behind robot_1: the cell is not free at robot_0's turn, so robot_0 waits.
    assert plan(corridor, [(0, 0), (0, 1)], [(0, 2), (0, 3)]) == [WAIT, RIGHT]


def test_a_robot_waits_and_pushes_a_later_robot_out_of_its_way():
    # robot_0 (top priority) wants (0, 1), held by robot_1, which would rather stay (it wants robot_0's cell).
    grid = np.zeros((2, 3), dtype=bool)
    planner, positions, goals = LifelongPlanner(grid), [(0, 0), (0, 1)], [(0, 2), (0, 0)]
    actions, priorities = planner.plan(positions, goals, [5.0, 0.5])
    assert actions[0] == WAIT and actions[1] in (RIGHT, DOWN)  # robot_1 makes way; (0, 1) is kept empty
    positions = moved(grid, positions, actions)
    assert planner.plan(positions, goals, priorities)[0][0] == RIGHT


def test_a_robot_in_a_dead_end_gets_out_first():
    # robot_1 sits in the dead end (0, 0), robot_0's delivery point; its only way out is robot_0's cell.
    obstacles = np.array([[False, False, False, True], [True, False, False, False]])
    planner, positions, goals = LifelongPlanner(obstacles), [(0, 1), (0, 0)], [(0, 0), (1, 3)]
    priorities = [9.5, 0.25]
    for _ in range(8):
        actions, priorities = planner.plan(positions, goals, priorities)
        positions = moved(obstacles, positions, actions)
        if positions[0] == goals[0]:
            break
    assert positions[0] == goals[0]


def moved(obstacles, positions, actions):
    """The sequential rule, for the hand-made states: each move in index order into a cell free at that moment."""
    positions = list(positions)
    for i, a in enumerate(actions):
        if a == WAIT:
            continue
        (r, c), (dr, dc) = positions[i], warehouse_env.core.DELTAS[a]
        cell = (r + dr, c + dc)
        assert 0 <= cell[0] < obstacles.shape[0] and 0 <= cell[1] < obstacles.shape[1] and not obstacles[cell]
        assert cell not in positions, f"robot_{i}'s move is blocked"
        positions[i] = cell
    return positions


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("density", [0.0, 0.2])
def test_no_move_is_blocked(seed, density):
    config = WarehouseConfig.random(16, 16, 48, density, seed=seed, max_cycles=100, **LIFELONG)
    summary = play_lifelong(parallel_env(config), seed=seed)
    assert sum(summary["collisions"].values()) == 0
    assert sum(summary["deliveries"].values()) > 0


def test_every_robot_delivers_again_and_again():
    config = WarehouseConfig.from_ascii(WAREHOUSE, goals=[(2, 0), (2, 9), (0, 5), (6, 5), (4, 3), (4, 6)],
                                        max_cycles=500, **LIFELONG)
    summary = play_lifelong(parallel_env(config), seed=0)
    assert min(summary["deliveries"].values()) >= 10
    assert sum(summary["collisions"].values()) == 0


def test_throughput_is_the_same_for_the_same_seed():
    runs = [play_lifelong(parallel_env(crowded(1)), seed=s)["throughput"] for s in (3, 3, 4)]
    assert runs[0] == runs[1]
    assert runs[0] > 0 and runs[2] > 0


@pytest.mark.parametrize("seed", range(3))
def test_it_beats_greedy_without_waiting_on_a_crowded_map(seed):
    pibt, greedy = (play_lifelong(parallel_env(crowded(seed)), seed=seed, policy=p) for p in ("pibt", "greedy"))
    assert pibt["throughput"] > 3 * greedy["throughput"]
    assert sum(greedy["collisions"].values()) > 0


def test_throughput_is_the_envs_deliveries_per_cycle():
    summary = play_lifelong(parallel_env(crowded(0)), seed=0)
    assert summary["cycles"] == 128
    assert summary["throughput"] == pytest.approx(sum(summary["deliveries"].values()) / 128)


@pytest.mark.parametrize(("fields", "message"), [
    ({"tasks": "one-shot"}, "needs tasks='lifelong' and wait_action=True"),
    ({"wait_action": False}, "needs tasks='lifelong' and wait_action=True"),
])
def test_configs_it_cannot_play_are_refused(fields, message):
    config = crowded(0, **fields)
    with pytest.raises(ValueError, match=message):
        play_lifelong(parallel_env(config))


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="unknown policy 'astar'"):
        play_lifelong(parallel_env(crowded(0)), policy="astar")
    with pytest.raises(TypeError, match=r"needs the parallel env \(warehouse_env.parallel_env\(config\)\)"):
        play_lifelong("12x12")
    with pytest.raises(ValueError, match=r"obstacle mask"):
        LifelongPlanner(np.zeros(5, dtype=bool))
    with pytest.raises(TypeError, match=r"call play_lifelong\(parallel_env\(config\)\)"):
        LifelongPlanner(crowded(0))
    planner = LifelongPlanner(np.zeros((3, 3), dtype=bool))
    with pytest.raises(ValueError, match="one goal and one priority per robot"):
        planner.plan([(0, 0)], [(1, 1), (2, 2)], [0.5])
    with pytest.raises(ValueError, match="two robots share a cell"):
        planner.plan([(0, 0), (0, 0)], [(1, 1), (2, 2)], [0.5, 0.25])
