"""The numbers of docs/results.md section 1 are today's: a cheap subset of its runs is trained again here.

Section 1 pastes the ``table4.md`` that ``make reproduce`` writes, between
``<!-- make reproduce: table4.md -->`` and ``<!-- end of table4.md -->``.
Tabular Q-learning uses numpy's exact arithmetic only, so retraining one of
its runs gives the numbers printed to the last digit on any x86-64 CPU. A DQN
run's float32 arithmetic rounds by the CPU's instruction set, so on another
machine it gives other numbers: the docs state how far they moved across the
machines and settings measured, and a DQN run retrained here must land within
that. A change of the env or the learners that moves them fails here until
the docs are regenerated.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from warehouse_rl.commands.cli import build_parser
from warehouse_rl.commands.reproduce import preset_specs, run_plan
from warehouse_rl.experiments.runner import run_one

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results.md"
START, END = "<!-- make reproduce: table4.md -->", "<!-- end of table4.md -->"

RETRAINED = [("tuned", 1, "q", 0), ("tuned", 2, "q", 0), ("paper", 1, "q", 0), ("tuned", 3, "dqn", 0)]
"""(preset, case, trainer, seed) of the runs retrained: the cheap ones, about 40 CPU seconds in all."""


def pasted() -> str:
    text = RESULTS.read_text()
    assert START in text and END in text, f"docs/results.md lost its {START} block"
    return text.split(START, 1)[1].split(END, 1)[0]


def per_seed_rows() -> dict[tuple[str, int, str, int], tuple[list[str], list[str]]]:
    """The "Per seed" table: (preset, case, trainer, seed) -> (rewards, moves) as printed."""
    section = pasted().split("## Per seed", 1)[1]
    rows = {}
    for preset, case, trainer, seed, rewards, moves in re.findall(
            r"^\| (\w+) \| (\d) \| (\w+) \| (\d+) \| ([-\d., ]+) \| ([-\d., ]+) \|$", section, re.M):
        rows[preset, int(case), trainer, int(seed)] = (rewards.split(", "), moves.split(", "))
    return rows


def reward_table() -> list[list[str]]:
    """The cells of the side-by-side reward table, one list per case and agent."""
    section = pasted().split("## Reward", 1)[1].split("## Moves", 1)[0]
    return [[c.strip() for c in line.strip("|").split("|")] for line in section.splitlines()
            if re.match(r"^\| \d", line)]


def test_the_side_by_side_means_are_the_means_of_the_seeds():
    header = pasted().split("## Reward", 1)[1].split("\n| ", 1)[1].split("\n")[0]
    head = [c.strip() for c in header.strip(" |").split("|")]
    assert head[-2:] == ["optimum", "seeds"]
    presets = [h.split(":")[0] for h in head[4:-2]]
    rows, seen = per_seed_rows(), 0
    for cells in reward_table():
        case, trainer, agent = int(cells[0]), cells[1], int(cells[2]) - 1
        for preset, cell in zip(presets, cells[4:]):
            seeds = [float(r[agent]) for key, (r, _) in rows.items() if key[:3] == (preset, case, trainer)]
            assert seeds, (preset, case, trainer)
            assert float(cell.split(" ± ")[0]) == pytest.approx(np.mean(seeds), abs=0.006), (preset, case, agent)
            seen += 1
    assert seen >= 3 * 13


def stated_spread() -> tuple[float, float]:
    """How far a tuned DQN run's reward and moves per robot moved across machines, as section 1 states it."""
    found = re.search(r"a tuned DQN run's reward per robot moved by at most ([\d.]+) and its moves by at most "
                      r"([\d.]+)", " ".join(RESULTS.read_text().split()))
    assert found, "docs/results.md section 1 no longer states the spread of DQN's numbers across machines"
    return float(found.group(1)), float(found.group(2))


@pytest.mark.parametrize(("preset", "case", "trainer", "seed"), RETRAINED, ids=lambda v: str(v))
def test_a_run_of_the_docs_gives_the_numbers_printed(preset, case, trainer, seed, tmp_path):
    if trainer == "dqn":
        pytest.importorskip("torch")
    printed = per_seed_rows()[preset, case, trainer, seed]
    args = build_parser().parse_args(["reproduce", "--preset", preset, "--cases", str(case), "--trainer", trainer,
                                      "--seed", str(seed), "--seeds", "1"])
    (spec,) = preset_specs(args, preset, run_plan([case], trainer), tmp_path, {case: 1})[case, trainer]
    last = run_one(spec)["last"]
    if trainer == "q":  # exact arithmetic: the same digits on any CPU
        assert [f"{v['return']:.2f}" for v in last.values()] == printed[0]
        assert [f"{v['moves']:.1f}" for v in last.values()] == printed[1]
        return
    reward, moves = stated_spread()
    assert [v["return"] for v in last.values()] == pytest.approx([float(r) for r in printed[0]], abs=reward + 0.005)
    assert [v["moves"] for v in last.values()] == pytest.approx([float(m) for m in printed[1]], abs=moves + 0.05)
