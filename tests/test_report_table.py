"""The report's data in one table, and everything that reads it agrees with it."""

from __future__ import annotations

import pytest

from warehouse_env import paper_case
from warehouse_env.report import CASE_NUMBERS, CASES, check_cases, same_warehouse
from warehouse_rl.commands.cli import build_parser
from warehouse_rl.experiments import analysis


def test_the_table_agrees_with_the_envs_of_the_cases():
    assert CASE_NUMBERS == (1, 2, 3, 4, 5)
    for k, case in CASES.items():
        config = paper_case(k)
        assert config.n_robots == case.robots
        assert bool(config.obstacles) == case.obstacles
        assert all(len(values) == case.robots for values in case.table_iv.values())
    assert [k for k in CASES if same_warehouse(k) is not None] == [2, 3]
    assert paper_case(2) == paper_case(3) and same_warehouse(2) == 3


def test_the_analysis_and_the_commands_read_it():
    assert analysis.CASE_ALGORITHMS == {1: "q", 2: "q", 3: "dqn", 4: "dqn", 5: "dqn"}
    assert analysis.SAME_WAREHOUSE == {2: 3, 3: 2}
    assert analysis.REPORT_TABLE_IV[4]["collisions"] == (3.2, 2.4, 0.3, 0.8)
    commands = build_parser()._subparsers._group_actions[0].choices
    for name in ("train", "sweep"):
        case = next(a for a in commands[name]._actions if "--case" in a.option_strings)
        assert tuple(case.choices) == CASE_NUMBERS
        assert "4 4 robots without obstacles (dqn)" in case.help


def test_an_unknown_case_is_one_clear_error():
    with pytest.raises(ValueError, match=r"^unknown case\(s\) \[0, 7\]: the report has cases 1, 2, 3, 4 and 5$"):
        check_cases([1, 0, 7])
