"""Lifelong tasks, the wait action and the counter-based draws: the rules, their errors, the same bits everywhere."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

import warehouse_env
from warehouse_env import WarehouseConfig, draws
from warehouse_env.core import WAIT

SMALL = "A . . .\n. # . a\nB . b ."


def lifelong(text: str = SMALL, **fields) -> WarehouseConfig:
    return WarehouseConfig.from_ascii(text, **{"tasks": "lifelong", "wait_action": True,
                                               "observation": "channels", **fields})


def test_the_hash_is_a_bijection_of_splitmix64_and_draws_stay_in_range():
    assert draws.mix(0) == 0  # SplitMix64's finaliser fixes 0
    outputs = {draws.mix(x) for x in range(1 << 14)}
    assert len(outputs) == 1 << 14
    for choices in (1, 2, 7, 1000, 2**31 - 1):
        picks = [draws.draw(12345, robot, n, choices) for robot in range(3) for n in range(200)]
        assert min(picks) >= 0 and max(picks) < choices


def test_draws_are_uniform_enough_for_a_task_list():
    counts = Counter(draws.draw(99, 0, n, 10) for n in range(20000))
    assert set(counts) == set(range(10))
    assert max(counts.values()) - min(counts.values()) < 400  # 2000 expected each; 5 sigma is about 210


def test_the_kernel_computes_the_same_draws():
    pytest.importorskip("numba")
    from warehouse_env.batch import kernels

    rng = np.random.default_rng(0)
    for key in [0, 1, (1 << 63) - 1, *rng.integers(0, 1 << 63, 20).tolist()]:
        for robot, number, choices in ((0, 0, 5), (3, 17, 1000), (255, 123456, 2**31 - 1)):
            expected = draws.draw(key, robot, number, choices)
            assert kernels.draw(np.uint64(key), robot, number, choices) == expected
    assert kernels.mix(np.uint64(12345)) == draws.mix(12345)


def test_a_delivery_draws_a_free_task_cell_at_once_and_the_robot_goes_on():
    env = warehouse_env.parallel_env(lifelong("A a . .\n. . . .", max_cycles=50))
    env.reset(seed=3)
    world = env.world
    _, rewards, terminations, truncations, infos = env.step({"robot_0": 0})
    assert rewards["robot_0"] == 10.0 and not terminations["robot_0"] and not truncations["robot_0"]
    assert infos["robot_0"]["deliveries"] == 1 and not infos["robot_0"]["delivered"]
    assert world.goals[0] != (0, 1) and infos["robot_0"]["delivery_point"] == world.goals[0]
    assert env.agents == ["robot_0"]


def test_new_delivery_points_avoid_the_robot_and_the_other_robots_delivery_points():
    config = lifelong(max_cycles=3000)
    env = warehouse_env.parallel_env(config)
    env.reset(seed=0)
    world, rng, drawn = env.world, np.random.default_rng(1), 0
    free = {(r, c) for r in range(3) for c in range(4)} - {(1, 1)}
    while env.agents:
        before = list(world.goals)
        env.step({a: int(rng.integers(5)) for a in env.agents})
        for i, (old, new) in enumerate(zip(before, world.goals)):
            if old != new:
                drawn += 1
                assert new in free and new != world.positions[i] and new not in world.goals[:i] + world.goals[i + 1:]
    assert drawn >= 100 and env.episode_summary()["throughput"] == drawn / 3000


def test_task_cells_are_the_only_delivery_points_drawn():
    cells = [(0, 3), (2, 0), (2, 3)]
    env = warehouse_env.env(lifelong(task_cells=cells, max_cycles=2000))
    env.reset(seed=4)
    seen, rng = set(), np.random.default_rng(2)
    for _agent in env.agent_iter():
        _, _, termination, truncation, info = env.last()
        seen.add(info["delivery_point"])
        env.step(None if termination or truncation else int(rng.integers(5)))
    assert seen - {(1, 3), (2, 2)} == set(cells)  # the map's own first delivery points, then the task cells


def test_one_seed_fixes_every_delivery_point_and_unseeded_resets_go_on():
    def goals(env, seed):
        env.reset(seed=seed)
        rng, out = np.random.default_rng(0), []
        for _ in range(2):
            while env.agents:
                env.step({a: int(rng.integers(5)) for a in env.agents})
                out.append(tuple(env.world.goals))
            env.reset()
        return out

    config = lifelong(max_cycles=300)
    first = goals(warehouse_env.parallel_env(config), 7)
    assert first == goals(warehouse_env.parallel_env(config), 7)
    assert first != goals(warehouse_env.parallel_env(config), 8)
    assert first[:300] != first[300:]  # the second episode has a key of its own


def test_the_wait_action_stays_pays_the_move_reward_and_is_never_blocked():
    env = warehouse_env.parallel_env(WarehouseConfig.from_ascii("A B a b", wait_action=True, action_mask=True))
    _, infos = env.reset(seed=0)
    assert env.action_space("robot_0").n == 5 and infos["robot_0"]["action_mask"].tolist() == [1, 0, 0, 0, 1]
    _, rewards, _, _, infos = env.step({"robot_0": WAIT, "robot_1": WAIT})
    assert rewards == {"robot_0": -0.1, "robot_1": -0.1}
    assert infos["robot_0"]["position"] == (0, 0) and infos["robot_0"]["moves"] == 1
    assert infos["robot_0"]["collisions"] == 0
    with pytest.raises(ValueError, match=r"must be in 0\.\.4 \(0 right, 1 left, 2 up, 3 down, 4 wait\), got 5"):
        env.step({"robot_0": 5, "robot_1": 0})
    with pytest.raises(ValueError, match=r"must be in 0\.\.3 \(0 right, 1 left, 2 up, 3 down\), got 4"):
        plain = warehouse_env.parallel_env()
        plain.reset(seed=0)
        plain.step(dict.fromkeys(plain.agents, 4))


@pytest.mark.parametrize(("fields", "message"), [
    ({"observation": "paper"}, "observation='channels' or 'local'"),
    ({"finished": "remove"}, "finished must stay 'park'"),
    ({"reward_closer": 0.5}, "reward_closer .* is not available with tasks='lifelong'"),
    ({"task_cells": [(0, 1)]}, "more task cells than robots"),
    ({"task_cells": [(1, 1), (0, 1), (0, 2)]}, r"task_cells\[0\] = \(1, 1\) is an obstacle"),
    ({"task_cells": [(0, 1), (0, 1), (0, 2)]}, "lists a cell twice"),
    ({"tasks": "forever"}, "tasks"),
])
def test_lifelong_configs_that_cannot_work_are_refused_in_one_line(fields, message):
    with pytest.raises((ValueError, TypeError), match=message) as error:
        lifelong(**fields)
    assert "\n" not in str(error.value)


def test_task_cells_need_lifelong_tasks_and_robots_in_one_region():
    with pytest.raises(ValueError, match="task_cells only applies to tasks='lifelong'"):
        WarehouseConfig(task_cells=[(0, 1)])
    with pytest.raises(ValueError, match="needs every robot in one region"):
        lifelong("A a .\n# # #\nb . B")


def test_the_planners_refuse_lifelong_tasks_and_the_wait_action():
    from warehouse_env.planning import optimal_plan

    with pytest.raises(ValueError, match="lifelong baseline"):
        optimal_plan(lifelong())
    with pytest.raises(ValueError, match="wait_action=False"):
        optimal_plan(warehouse_env.paper_case(1, wait_action=True))


def test_episode_rows_count_deliveries_and_the_summary_gives_the_throughput():
    from warehouse_rl.commands.helpers import optimum, summary
    from warehouse_rl.common import play_episode

    env = warehouse_env.env(lifelong(max_cycles=400))
    rng = np.random.default_rng(3)
    rows = play_episode(env, lambda agent, obs, info: int(rng.integers(5)), seed=0).rows(0)
    counts = env.episode_summary()["deliveries"]
    assert [r["delivered"] for r in rows] == list(counts.values()) and sum(counts.values()) > 10
    assert optimum(env) is None
    text = summary(rows, 1, None)
    assert "no optimum (lifelong)" in text
    assert text.splitlines()[-1].endswith(f"{env.episode_summary()['throughput']:.3f}")
