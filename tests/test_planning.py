"""The planners against brute force, the bound, the env's replay, and bad input.

The brute force below is an exhaustive search over every joint action sequence
(memoised on the state, so it is exact and finite): each move comes from the
core's ``Warehouse.move``, the turn order is written out here independently of
the planner. Every plan the planners return is replayed through the AEC env.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import warehouse_env
from warehouse_env import WarehouseConfig, paper_case
from warehouse_env.core import Warehouse
from warehouse_env.layouts import to_ascii
from warehouse_env.planning import Plan, feasible_plan, optimal_plan, replay, upper_bound

RIGHT, LEFT, UP, DOWN = 0, 1, 2, 3


def brute_force(config: WarehouseConfig) -> float:
    """The best joint return over all plans, by exhaustive search with memoisation."""
    world = Warehouse(
        config.obstacle_mask(), config.spawns, config.goals,
        rewards=(config.reward_move, config.reward_blocked, config.reward_delivered),
        reward_closer=config.reward_closer, remove_finished=config.finished == "remove",
    )
    world.reset()
    n, horizon = config.n_robots, config.max_cycles

    @functools.cache
    def best(positions, done, i, cycle):
        if all(done):
            return 0.0
        if i == n:
            return best(positions, done, 0, cycle + 1)
        if cycle == horizon:
            return 0.0
        if done[i]:
            return best(positions, done, i + 1, cycle)
        values = []
        for action in range(4):
            world.restore((positions, done))
            _, reward = world.move(i, action)
            values.append(reward + best(tuple(world.positions), tuple(world.done), i + 1, cycle))
        return max(values)

    return best(tuple(config.spawns), (False,) * n, 0, 0)


def replayed(config: WarehouseConfig, plan: Plan) -> dict:
    return replay(warehouse_env.env(config), plan)


SMALL_MAPS = [
    (rows, n, density, seed, horizon)
    for rows, n, density, horizons in [
        (4, 2, 0.2, (5, 9, 16)), (5, 2, 0.25, (5, 9, 16)), (6, 2, 0.3, (9, 14)), (5, 3, 0.3, (5, 9)),
    ]
    for seed in range(3)
    for horizon in horizons
]
"""(rows, robots, obstacle density, seed, max_cycles) of the small random maps (rows x rows+1)."""


@pytest.mark.parametrize("rows, n, density, seed, horizon", SMALL_MAPS)
def test_exact_equals_brute_force_and_its_replay(rows, n, density, seed, horizon):
    config = WarehouseConfig.random(rows, rows + 1, n, density, seed=seed, max_cycles=horizon)
    plan = optimal_plan(config)
    metrics = replayed(config, plan)
    assert plan.optimal and plan.kind == "optimal"
    assert plan.total_return == pytest.approx(brute_force(config), abs=1e-9)
    assert metrics["total_return"] == pytest.approx(plan.total_return, abs=1e-9)
    assert metrics["returns"] == pytest.approx(plan.returns)
    assert upper_bound(config).total_return >= plan.total_return - 1e-9
    assert feasible_plan(config).total_return <= plan.total_return + 1e-9


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    horizon=st.integers(3, 10),
    density=st.sampled_from([0.0, 0.2, 0.35]),
    finished=st.sampled_from(["park", "remove"]),
)
def test_exact_planner_on_any_small_map(seed, horizon, density, finished):
    config = WarehouseConfig.random(4, 4, 2, density, seed=seed, max_cycles=horizon, finished=finished)
    plan = optimal_plan(config)
    assert plan.total_return == pytest.approx(brute_force(config), abs=1e-9)
    assert feasible_plan(config).total_return <= plan.total_return + 1e-9 <= upper_bound(config).total_return + 2e-9


@pytest.mark.parametrize(
    "fields",
    [
        {"finished": "remove"},
        {"reward_closer": 0.05},
        {"reward_blocked": -0.15, "reward_delivered": 3.0},
        {"reward_move": 0.0},
    ],
)
def test_exact_equals_brute_force_under_other_rules(fields):
    for seed in range(2):
        config = WarehouseConfig.random(4, 5, 2, 0.2, seed=seed, max_cycles=7, **fields)
        plan = optimal_plan(config)
        assert plan.total_return == pytest.approx(brute_force(config), abs=1e-9)
        assert replayed(config, plan)["total_return"] == pytest.approx(plan.total_return, abs=1e-9)
        assert upper_bound(config).total_return >= plan.total_return - 1e-9
        assert feasible_plan(config).total_return <= plan.total_return + 1e-9


EDGE_CASES = {
    "one robot in a corridor": WarehouseConfig.from_ascii("A . . a", max_cycles=8),
    "a column too long for the horizon": WarehouseConfig.from_ascii("A\n.\n.\na", max_cycles=2),
    "one cycle, delivered": WarehouseConfig.from_ascii("A a", max_cycles=1),
    "one cycle, four robots": paper_case(5, max_cycles=1),
    "removed and fixed agents": WarehouseConfig.from_ascii(
        ". A a . B\n. . . . b", finished="remove", fixed_agents=True, max_cycles=6
    ),
    "parked in the way, fixed agents": WarehouseConfig.from_ascii("A a . b B", fixed_agents=True, max_cycles=4),
}


@pytest.mark.parametrize("config", list(EDGE_CASES.values()), ids=list(EDGE_CASES))
def test_every_planner_on_edge_cases(config):
    plan = optimal_plan(config)
    assert plan.optimal and plan.total_return == pytest.approx(brute_force(config), abs=1e-9)
    assert replayed(config, plan)["total_return"] == pytest.approx(plan.total_return, abs=1e-9)
    assert feasible_plan(config).total_return <= plan.total_return + 1e-9 <= upper_bound(config).total_return + 2e-9


def test_no_random_plan_beats_the_optimum():
    config = WarehouseConfig.random(5, 5, 3, 0.2, seed=7, max_cycles=30)
    best = optimal_plan(config).total_return
    rng = np.random.default_rng(0)
    env = warehouse_env.env(config)
    for episode in range(200):
        env.reset()
        for _agent in env.agent_iter():
            _, _, terminated, truncated, _ = env.last()
            env.step(None if terminated or truncated else int(rng.integers(4)))
        assert sum(env.episode_summary()["returns"].values()) <= best + 1e-9, episode


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_presets_reach_the_bound_without_collisions(k):
    config = paper_case(k)
    plan = optimal_plan(config)
    metrics = replayed(config, plan)
    assert plan.optimal
    assert plan.total_return == pytest.approx(upper_bound(config).total_return)
    assert plan.total_return == pytest.approx(8.3 * config.n_robots)
    assert metrics["success"] and sum(metrics["collisions"].values()) == 0
    assert len(plan.actions) == 18 * config.n_robots


DETOUR = """
A a b .
. # # .
B . . .
"""
"""A delivers in one move and parks on the top route that B's shortest path (4 moves) takes,
so B goes round the bottom (6 moves)."""


def test_robot_detours_around_a_parked_robot():
    config = WarehouseConfig.from_ascii(DETOUR, max_cycles=12)
    plan = optimal_plan(config)
    assert plan.total_return == pytest.approx(brute_force(config))
    assert plan.returns == pytest.approx({"robot_0": 10.0, "robot_1": 9.5})
    assert upper_bound(config).returns["robot_1"] == pytest.approx(9.7)
    metrics = replayed(config, plan)
    assert metrics["moves"] == {"robot_0": 1, "robot_1": 6}
    assert sum(metrics["collisions"].values()) == 0


def test_removed_robots_free_the_short_route():
    config = WarehouseConfig.from_ascii(DETOUR, finished="remove")
    plan = optimal_plan(config)
    assert plan.total_return == pytest.approx(upper_bound(config).total_return)
    assert replayed(config, plan)["moves"] == {"robot_0": 1, "robot_1": 4}


PASSING_BAY = """
A . . . B
# # . # #
"""
"""Head-on in a corridor with one bay: no plan has both robots on shortest paths."""


def test_no_collision_free_shortest_plan():
    config = WarehouseConfig.from_ascii(PASSING_BAY, goals=[(0, 4), (0, 0)], max_cycles=20)
    plan = optimal_plan(config)
    best = brute_force(config)
    assert plan.total_return == pytest.approx(best)
    assert plan.total_return < upper_bound(config).total_return - 0.1
    metrics = replayed(config, plan)
    assert metrics["success"]
    shortest = {"robot_0": 4, "robot_1": 4}
    assert any(metrics["moves"][a] > shortest[a] or metrics["collisions"][a] for a in shortest)
    assert feasible_plan(config).total_return <= plan.total_return + 1e-9


def test_robots_that_cannot_pass_get_the_truncated_optimum():
    config = WarehouseConfig.from_ascii("A . . B", goals=[(0, 3), (0, 0)], max_cycles=12)
    plan = optimal_plan(config)
    assert plan.optimal and not plan.success
    assert plan.cycles == 12
    assert plan.total_return == pytest.approx(brute_force(config))
    assert replayed(config, plan)["total_return"] == pytest.approx(plan.total_return)


def test_a_walled_off_delivery_point_is_refused_before_planning():
    with pytest.raises(ValueError, match="cannot be reached"):
        WarehouseConfig.from_ascii("A . # a")


def test_budget_exhausted_is_labelled_and_bounded():
    config = WarehouseConfig.random(6, 6, 3, 0.2, seed=0)
    exact = optimal_plan(config)
    cut = optimal_plan(config, max_nodes=3)
    assert cut.kind == "budget-exhausted" and not cut.optimal
    assert cut.total_return <= exact.total_return + 1e-9 <= cut.bound + 2e-9
    assert replayed(config, cut)["total_return"] == pytest.approx(cut.total_return)


def test_bound_and_feasible_plan_are_labelled():
    config = paper_case(5)
    bound, feasible = upper_bound(config), feasible_plan(config)
    assert (bound.kind, bound.optimal, bound.actions) == ("bound", False, ())
    assert bound.returns == pytest.approx(dict.fromkeys(config.agents, 8.3))
    assert (feasible.kind, feasible.optimal) == ("feasible", False)
    assert replayed(config, feasible)["total_return"] == pytest.approx(feasible.total_return)


def test_a_bound_too_far_for_the_horizon_counts_wandering():
    config = paper_case(1, max_cycles=10)
    bound = upper_bound(config)
    assert not bound.delivered["robot_0"]
    assert bound.total_return == pytest.approx(-1.0)
    plan = optimal_plan(config)
    assert plan.optimal and not plan.success
    assert plan.total_return == pytest.approx(bound.total_return)


def test_replay_refuses_plans_that_do_not_fit():
    config = paper_case(2)
    plan = optimal_plan(config)
    env = warehouse_env.env(config)
    with pytest.raises(ValueError, match="still acts"):
        replay(env, dataclasses.replace(plan, actions=plan.actions[:-1], agents=plan.agents[:-1]))
    with pytest.raises(ValueError, match="turn order"):
        replay(env, dataclasses.replace(plan, agents=plan.agents[::-1]))
    with pytest.raises(ValueError, match="ended after"):
        replay(env, dataclasses.replace(plan, actions=plan.actions + (0,), agents=plan.agents + ("robot_0",)))
    with pytest.raises(TypeError, match="AEC env"):
        replay(warehouse_env.parallel_env(config), plan)
    with pytest.raises(ValueError, match="turn order; replay a plan on an env made from the config it was planned for"):
        replay(env, optimal_plan(paper_case(1)))
    with pytest.raises(ValueError, match="upper bound .* no actions to replay"):
        replay(env, upper_bound(config))
    with pytest.raises(ValueError, match="one robot per action"):
        dataclasses.replace(plan, agents=())


def test_fixed_agents_replay_skips_finished_robots():
    config = paper_case(2, fixed_agents=True)
    plan = optimal_plan(config)
    assert replayed(config, plan)["total_return"] == pytest.approx(plan.total_return)


@pytest.mark.parametrize(
    "fields, message",
    [
        ({"reward_move": 0.5}, "reward_move <= 0"),
        ({"reward_closer": -0.1}, "reward_closer >= 0"),
        ({"random_maps": 0.1}, "fixed map"),
    ],
)
def test_bad_configs_are_refused(fields, message):
    with pytest.raises(ValueError, match=message):
        optimal_plan(paper_case(2, **fields))


def test_bad_budget_is_refused():
    with pytest.raises(ValueError, match="max_nodes"):
        optimal_plan(paper_case(1), max_nodes=0)


# --- the command line and the benchmark ---------------------------------------------------------


def test_cli_plans_a_case_and_prints_the_optimum(capsys):
    from warehouse_rl.commands.cli import main

    assert main(["plan", "--case", "2"]) == 0
    out = capsys.readouterr().out
    assert "optimum: 16.60 (proven optimal" in out
    assert "robot_1: 8.30 (delivers, 0 collisions)" in out
    assert "replay through the env: return 16.60, 0 collisions, 2/2 delivered, 18 cycles" in out
    assert out.count("cycle ") == 19


def test_cli_plans_a_map_file_with_goals_and_writes_a_gif(tmp_path, capsys):
    from PIL import Image

    from warehouse_rl.commands.cli import main

    path = tmp_path / "bay.txt"
    path.write_text(PASSING_BAY)
    gif = tmp_path / "bay.gif"
    assert main(["plan", "--map", str(path), "--goals", "0,4;0,0", "--no-frames", "--gif", str(gif)]) == 0
    out = capsys.readouterr().out
    plan = optimal_plan(WarehouseConfig.from_ascii(PASSING_BAY, goals=[(0, 4), (0, 0)]))
    assert f"optimum: {plan.total_return:.2f} (proven optimal" in out
    assert "cycle " not in out
    with Image.open(gif) as image:
        assert image.n_frames == plan.cycles + 1


def test_cli_reports_bad_goals_and_a_stuck_map(tmp_path, capsys):
    from warehouse_rl.commands.cli import main

    path = tmp_path / "corridor.txt"
    path.write_text("A . . B")
    assert main(["plan", "--map", str(path), "--goals", "0,3;x"]) == 2
    assert "'row,col' pair" in capsys.readouterr().err
    assert main(["plan", "--map", str(path), "--goals", "0,3;0,0", "--max-cycles", "6", "--no-frames"]) == 0
    assert "no plan delivers every robot within max_cycles=6" in capsys.readouterr().out


def test_cli_labels_an_exhausted_budget(tmp_path, capsys):
    from warehouse_rl.commands.cli import main

    path = tmp_path / "crowded.txt"
    config = WarehouseConfig.random(10, 10, 12, 0.2, seed=1)
    path.write_text(to_ascii(config.rows, config.cols, config.obstacles, config.spawns, config.goals))
    assert main(["plan", "--map", str(path), "--max-nodes", "5", "--no-frames"]) == 0
    assert "best plan found: 101.60 (NOT proven optimal" in capsys.readouterr().out


def test_a_plan_that_reaches_the_bound_is_optimal_whatever_the_budget():
    plan = optimal_plan(paper_case(5), max_nodes=5)
    assert (plan.kind, plan.optimal, plan.nodes) == ("optimal", True, 5)
    assert plan.total_return == pytest.approx(upper_bound(paper_case(5)).total_return)


def test_benchmark_measures_and_verifies_a_preset(load_benchmark):
    bench = load_benchmark("planning_speed")
    row = bench.measure("paper case 5", paper_case(5), max_nodes=10_000)
    assert (row["kind"], row["collisions"]) == ("optimal", 0)
    assert row["best return"] == pytest.approx(row["replay"]) == pytest.approx(row["bound"])
    assert "| paper case 5 | 4 |" in bench.table([row])


def test_docs_preset_table_matches_the_planner():
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "planning.md").read_text()
    rows = re.findall(r"^\| ([1-5]) \| (\d) \| ([\d.]+) \| ([\d., ]+) \| (\d+) \| (\d+) \| ([\d.]+) \| (\d+) \|$", text, re.M)
    assert [int(row[0]) for row in rows] == [1, 2, 3, 4, 5]
    for k, robots, optimum, each, collisions, cycles, bound, nodes in rows:
        plan = optimal_plan(paper_case(int(k)))
        assert int(robots) == len(plan.returns)
        assert f"{plan.total_return:.2f}" == optimum
        assert ", ".join(f"{v:.2f}" for v in plan.returns.values()) == each
        assert (sum(plan.collisions.values()), plan.cycles, plan.nodes) == (int(collisions), int(cycles), int(nodes))
        assert f"{upper_bound(paper_case(int(k))).total_return:.2f}" == bound


def test_docs_example_runs(capsys):
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "planning.md").read_text()
    namespace = {}
    for example in re.findall(r"```python\n(.*?)```", text, re.S):  # one namespace: later blocks use earlier names
        exec(compile(example, "docs/planning.md", "exec"), namespace)
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "optimal True 33.2"
    pibt, greedy, driven = (float(line.split()[0]) for line in out[-3:])
    assert driven == pibt > greedy and out[-3].split()[1] == "0"
