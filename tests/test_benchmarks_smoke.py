"""Smoke tests of benchmarks/env_throughput.py: its own-env loop, the do-nothing floor, the goal checks.

The peers (POGEMA, rware) are not run here: they need their own virtual
environments and the network.
"""

import pytest
from pettingzoo.test import api_test

from warehouse_env import paper_case


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("env_throughput")


@pytest.mark.parametrize("column", ["env", "raw_env", "parallel", "floor", "core-floor"])
def test_measurement_gives_a_positive_rate(bench, column):
    result = bench.measure(column, paper_case(5), seconds=0.1, warmup=0.02)
    assert result["agent_steps"] > 0
    assert result["cpu_seconds"] >= 0.1
    assert result["rate"] == pytest.approx(result["agent_steps"] / result["cpu_seconds"])
    assert result["wall_rate"] == pytest.approx(result["agent_steps"] / result["wall_seconds"])


@pytest.mark.parametrize("floor", ["DoNothingAEC", "CoreFloorAEC"])
def test_floors_pass_the_pettingzoo_api_test(bench, floor):
    api_test(getattr(bench, floor)(paper_case(5, max_cycles=3)), num_cycles=10)


def test_core_floor_moves_robots_through_the_core(bench):
    env = bench.CoreFloorAEC(paper_case(1))
    env.reset()
    before = env.observe("robot_0")
    env.step(0)
    after = env.observe("robot_0")
    assert before[0, 0] == 1 and after[0, 1] == 1 and after[0, 0] == 0


def test_aec_loop_counts_only_non_none_actions_and_resets(bench):
    steps = []

    class Recording(bench.DoNothingAEC):
        def step(self, action):
            steps.append(action)
            super().step(action)

    env = Recording(paper_case(5, max_cycles=2))
    driver = bench.aec_steps(env, list(range(4)) * 4, seed=0, chunk=1)
    counted = sum(next(driver) for _ in range(24))
    # 24 actions are three episodes of 2 cycles x 4 robots; the first two ended
    # with 4 None steps each, the third is ended but not yet stepped out.
    assert counted == 24
    assert sum(a is not None for a in steps) == 24
    assert steps.count(None) == 8


def test_goal_verdicts_follow_the_rates(bench):
    def cells(**rates):
        return {column: {"median": rate} for column, rate in rates.items()}

    table = {
        "10x10x4": cells(env=300.0, raw_env=70.0, floor=100.0, **{"pogema-pettingzoo": 100.0, "core-floor": 80.0},
                         rware=30.0),
        "64x64x64": cells(env=100.0, raw_env=60.0, floor=100.0, **{"core-floor": 100.0}),
    }
    verdicts = {g["goal"]: g["verdict"] for g in bench.goals(table)}
    assert verdicts == {
        "env() / pogema-pettingzoo at 10x10x4": "PASS",
        "env() / rware at 10x10x4": "FAIL",
        "raw_env / floor at 10x10x4": "PASS",
        "raw_env / core-floor at 10x10x4": "PASS",
        "raw_env / floor at 64x64x64": "FAIL",
        "raw_env / core-floor at 64x64x64": "FAIL",
        "env() cost per agent-step 64x64x64 / 10x10x4": "FAIL",
    }
