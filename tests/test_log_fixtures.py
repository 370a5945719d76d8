"""Training logs stay byte for byte what the recorded fixtures hold.

Each entry of :data:`RUNS` is a ``warehouse-rl train`` call (one after the
other for a resumed run); ``tests/fixtures/logs/<name>.csv`` is the
``episodes.csv`` it wrote when the fixtures were recorded. Any change to a
learner, the env or the seeding that changes a single number fails here.
Record them again (only after a change meant to alter results) with
``python tests/test_log_fixtures.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from warehouse_rl.commands.cli import main

FIXTURES = Path(__file__).parent / "fixtures" / "logs"

RUNS = {
    "q-case1-paper-seed0": [["--algo", "q", "--case", "1", "--episodes", "60", "--seed", "0"]],
    "q-case2-tuned-seed3": [["--algo", "q", "--case", "2", "--episodes", "40", "--seed", "3", "--preset", "tuned",
                             "--max-cycles", "120"]],
    "q-case5-report-seed1": [["--algo", "q", "--case", "5", "--episodes", "30", "--seed", "1", "--preset", "report",
                              "--max-cycles", "100"]],
    "dqn-case1-paper-seed0": [["--algo", "dqn", "--case", "1", "--episodes", "40", "--seed", "0",
                               "--max-cycles", "100"]],
    "dqn-case3-paper-seed2": [["--algo", "dqn", "--case", "3", "--episodes", "30", "--seed", "2",
                               "--max-cycles", "80"]],
    "dqn-case5-tuned-seed1": [["--algo", "dqn", "--case", "5", "--episodes", "30", "--seed", "1", "--preset", "tuned",
                               "--max-cycles", "60"]],
    "dqn-case4-sgd-per-sample": [["--algo", "dqn", "--case", "4", "--episodes", "20", "--seed", "4", "--max-cycles",
                                  "40", "--optimizer", "sgd", "--alpha", "0.01", "--per-sample", "true",
                                  "--batch-size", "4", "--gradient-steps", "2", "--target-sync", "7"]],
    "dqn-case2-resumed": [["--algo", "dqn", "--case", "2", "--episodes", "20", "--seed", "5", "--max-cycles", "60",
                           "--checkpoint-every", "7", "--combined-replay", "true"],
                          ["--resume", "--episodes", "20"]],
    "q-case3-resumed": [["--algo", "q", "--case", "3", "--episodes", "25", "--seed", "6", "--max-cycles", "80",
                         "--preset", "tuned"],
                        ["--resume", "--episodes", "25"]],
}
"""Fixture name -> the ``warehouse-rl train`` arguments of each call (``--out`` and ``--quiet`` added)."""


def train_log(name: str, out: Path) -> bytes:
    """The ``episodes.csv`` that the calls of ``RUNS[name]`` write into ``out``."""
    for argv in RUNS[name]:
        assert main(["train", *argv, "--out", str(out), "--quiet"]) == 0
    return (out / "episodes.csv").read_bytes()


@pytest.mark.parametrize("name", sorted(RUNS))
def test_log_is_byte_identical_to_its_fixture(name, tmp_path, capsys):
    expected = (FIXTURES / f"{name}.csv").read_bytes()
    assert len(expected.splitlines()) > 20
    assert train_log(name, tmp_path / name) == expected


def record() -> None:
    """Write every fixture from the code as it is now."""
    import tempfile

    FIXTURES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in RUNS:
            (FIXTURES / f"{name}.csv").write_bytes(train_log(name, Path(tmp) / name))
            print(f"wrote {FIXTURES / name}.csv")


if __name__ == "__main__":
    sys.exit(record())
