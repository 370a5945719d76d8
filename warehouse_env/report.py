"""The report's data in one table: its five cases (Table III), the trainer of each, and its Table IV.

Source: Dalbom and Eriksson, "Simulating Multi-Agent Systems Using Deep
Reinforcement Learning" (KTH, 2019). :data:`CASES` is the one place the
commands, the analysis and the benchmarks read the case numbers, the robots
and obstacles of each case, its trainer and its Table IV row from;
:func:`warehouse_env.paper_case` builds each case's warehouse from it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType


@dataclass(frozen=True)
class ReportCase:
    """One of the report's cases: its warehouse, its trainer, and its Table IV row."""

    number: int
    """The case's number in Table III, 1 to 5."""
    robots: int
    """Robots A, B, ... of the preset map (case 1 robot A only)."""
    obstacles: bool
    """Whether the preset map's 4 obstacles are in (case 4: the same corners without them)."""
    trainer: str
    """The trainer Table III gives the case: ``"q"`` (tabular Q-learning) or ``"dqn"``."""
    table_iv: Mapping[str, tuple[float, ...]]
    """Table IV: per metric (``return``, ``moves``, ``collisions``), one value per agent (agent 1 first),
    the means over the last 100 of 1000 episodes. The report's "steps" are our ``moves`` (blocked
    moves count as steps)."""

    def describe(self) -> str:
        """``"2 robots"``, ``"4 robots without obstacles"``: the case's warehouse in a few words."""
        return f"{self.robots} robot{'' if self.robots == 1 else 's'}" + ("" if self.obstacles else
                                                                         " without obstacles")


def _case(number: int, robots: int, trainer: str, reward, moves, collisions, *, obstacles: bool = True):
    row = MappingProxyType({"return": reward, "moves": moves, "collisions": collisions})
    return number, ReportCase(number, robots, obstacles, trainer, row)


CASES: Mapping[int, ReportCase] = MappingProxyType(dict([
    _case(1, 1, "q", (8.3,), (18.0,), (0.0,)),
    _case(2, 2, "q", (-1.9, -3.5), (119.3, 134.7), (0.0, 0.1)),
    _case(3, 2, "dqn", (7.4, 7.6), (19.3, 18.8), (0.4, 0.3)),
    _case(4, 4, "dqn", (1.6, 3.2, 7.8, 6.7), (24.9, 23.6, 18.5, 18.9), (3.2, 2.4, 0.3, 0.8), obstacles=False),
    _case(5, 4, "dqn", (0.56, 0.46, 4.7, 4.1), (23.5, 34.7, 24.3, 24.1), (3.5, 3.2, 1.6, 1.9)),
]))
"""The report's cases by number, as transcribed from its Tables III and IV."""

CASE_NUMBERS = tuple(CASES)
"""The case numbers, 1 to 5: the choices of every command's ``--case``."""


def same_warehouse(case: int) -> int | None:
    """The other case with the same warehouse (cases 2 and 3: 2 robots, 4 obstacles), if any."""
    mine = CASES[case]
    return next((k for k, other in CASES.items() if k != case and (other.robots, other.obstacles) ==
                 (mine.robots, mine.obstacles)), None)


def check_cases(cases) -> None:
    """A clear error naming the numbers in ``cases`` that are not the report's."""
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        raise ValueError(f"unknown case(s) {unknown}: the report has cases {', '.join(map(str, CASE_NUMBERS[:-1]))} "
                         f"and {CASE_NUMBERS[-1]}")


def case_help() -> str:
    """The ``--case`` help: each case's warehouse and Table III's trainer."""
    return "the report's case (Table III): " + "; ".join(
        f"{k} {case.describe()} ({case.trainer})" for k, case in CASES.items())
