"""Training logs stay byte for byte what the recorded fixtures hold, on any x86-64 CPU.

Each entry of :data:`RUNS` is a ``warehouse-rl train`` call (one after the
other for a resumed run); ``tests/fixtures/logs/<name>.csv`` is the
``episodes.csv`` it wrote when the fixtures were recorded. The runs are
recorded and checked in the portable determinism mode (a fresh process with
``WAREHOUSE_RL_DETERMINISM=portable``), whose bits do not depend on the CPU.
Any change to a learner, the env or the seeding that changes a single number
fails here. Record them again (only after a change meant to alter results)
with ``python tests/test_log_fixtures.py``.
"""

from __future__ import annotations

import json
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


def train_log(name: str, out: str) -> str:
    """The ``episodes.csv`` that the calls of ``RUNS[name]`` write into the folder ``out``, and the mode they ran in."""
    for argv in RUNS[name]:
        assert main(["train", *argv, "--out", out, "--quiet"]) == 0
    config = json.loads((Path(out) / "config.json").read_text())
    with open(Path(out) / "episodes.csv", newline="") as log:  # as written: the csv module ends rows with \r\n
        return {"log": log.read(), "mode": config["machine"]["mode"]}


@pytest.mark.parametrize("name", sorted(RUNS))
def test_log_is_byte_identical_to_its_fixture(name, tmp_path, portable_call):
    expected = (FIXTURES / f"{name}.csv").read_bytes().decode()
    assert len(expected.splitlines()) > 20
    run = portable_call("test_log_fixtures", "train_log", name, str(tmp_path / name))
    assert run["mode"] == "portable"
    assert run["log"] == expected


def record() -> None:
    """Write every fixture from the code as it is now, in the portable mode."""
    import tempfile

    from warehouse_rl import determinism

    determinism.use("portable")
    FIXTURES.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in RUNS:
            (FIXTURES / f"{name}.csv").write_bytes(train_log(name, str(Path(tmp) / name))["log"].encode())
            print(f"wrote {FIXTURES / name}.csv")


if __name__ == "__main__":
    sys.exit(record())
