"""The core on its own: the successor function, the rules of a cycle, the summary, copies.

The envs' tests exercise the core through PettingZoo; these pin the core's own
contract, which the planner and the benchmark floors rely on directly.
"""

from __future__ import annotations

import copy
import random

import numpy as np
import pytest

from warehouse_env import WarehouseConfig, paper_case
from warehouse_env.core import BLOCKED, DELIVERED, MOVED, Warehouse, next_mover
from warehouse_env.planning.problem import Problem
from warehouse_env.planning.search import search


def world_of(config: WarehouseConfig, **extra) -> Warehouse:
    return Warehouse(
        config.obstacle_mask(), config.spawns, config.goals,
        rewards=(config.reward_move, config.reward_blocked, config.reward_delivered),
        reward_closer=config.reward_closer, remove_finished=config.finished == "remove",
        max_cycles=config.max_cycles, fixed_agents=config.fixed_agents, **extra,
    )


@pytest.mark.parametrize("finished", ["park", "remove"])
@pytest.mark.parametrize("pad", [0, 2])
def test_outcome_changes_nothing_and_is_what_move_applies(finished, pad):
    config = WarehouseConfig.random(7, 9, 6, 0.2, seed=3, finished=finished, reward_closer=0.5)
    world = world_of(config, pad=pad)
    rng = random.Random(0)
    for _ in range(3000):
        live = [i for i in range(world.n_robots) if not world.done[i]]
        if not live:
            world.reset()
            continue
        i, action = rng.choice(live), rng.randrange(4)
        cells, positions = world.cells.copy(), list(world.positions)
        predicted = world.layout.outcome(i, world.positions[i], action, world.cells, world.goals[i])
        np.testing.assert_array_equal(world.cells, cells)
        assert world.positions == positions
        outcome, reward = world.move(i, action)
        assert (world.positions[i], outcome, reward) == predicted
        on_grid = [j for j in range(world.n_robots) if world.on_grid(j)]
        assert int((world.cells == 2).sum()) == len(on_grid)


def test_a_cycle_skips_done_robots_and_ends_the_ones_that_delivered():
    world = world_of(WarehouseConfig.from_ascii("A a . .\nB . . b"))
    assert world.play_turn(0) == (10.0, None)  # robot 0 delivers
    assert world.agent == 1
    assert world.play_turn(0) == (-0.1, [0])  # the cycle ends, and robot 0 with it
    assert world.order == [1] and world.agent == 1 and world.cycle == 1
    assert world.play_turn(0) == (-0.1, [])
    assert world.play_turn(0) == (10.0, [1])
    assert world.order == [] and world.agent == -1
    summary = world.summary(["robot_0", "robot_1"])
    assert summary["success"] and summary["makespan"] == 3 and summary["sum_of_costs"] == 4
    assert summary["delivered"] == {"robot_0": True, "robot_1": True}


def test_fixed_agents_end_together_and_truncation_ends_everyone_undone():
    world = world_of(WarehouseConfig.from_ascii("A a . .\nB . . b", fixed_agents=True, max_cycles=3))
    assert world.play_turn(0) == (10.0, None)
    assert world.play_turn(0) == (-0.1, [])  # robot 0 delivered, but fixed agents stay
    assert world.order == [0, 1]
    assert world.play_turn(3) == (0.0, None)  # a done robot's turn changes nothing
    assert world.play_turn(1) == (-0.1, [])
    assert world.play_turn(3) == (0.0, None)
    assert world.play_turn(1) == (-2.0, [0, 1])  # truncation at max_cycles ends everyone
    assert world.cycle == 3 and world.done == [True, False] and world.collisions == [0, 1]
    assert world.summary(["a", "b"])["makespan"] is None


@pytest.mark.parametrize("done, i, expected", [
    ((False, False, False), 0, (1, False)), ((False, True, False), 0, (2, False)),
    ((False, True, True), 0, (0, True)), ((True, True, False), 2, (2, True)), ((True, True), 1, (-1, True)),
])
def test_next_mover_skips_done_robots(done, i, expected):
    assert next_mover(done, i) == expected


def test_the_exact_search_never_moves_a_robot(monkeypatch):
    def refuse(self, i, action):
        raise AssertionError("the search must use the successor function, not move robots")

    problem = Problem(paper_case(5))
    monkeypatch.setattr(Warehouse, "move", refuse)
    found = search(problem, 10_000)
    assert found.actions is not None and problem.world.moves == [0] * 4


def test_a_copied_world_shares_no_state():
    world = world_of(paper_case(5))
    twin = copy.deepcopy(world)
    assert twin.move(0, 3)[0] == MOVED
    assert world.positions[0] == (0, 0) and twin.positions[0] == (1, 0)
    assert world.cells[0, 0] == 2 and twin.cells[0, 0] == 0
    assert world.move(0, 2)[0] == BLOCKED and twin.moves == [1, 0, 0, 0]


def test_delivered_robot_is_removed_from_the_occupancy_with_remove():
    world = world_of(WarehouseConfig.from_ascii("A a .", finished="remove"))
    assert world.move(0, 0)[0] == DELIVERED
    assert not world.on_grid(0) and world.occupancy().tolist() == [[0, 0, 0]]
