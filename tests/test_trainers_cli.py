"""``warehouse-rl train`` and ``warehouse-rl evaluate``: the public command-line contract."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import warehouse_env
from warehouse_env import paper_case
from warehouse_rl.algorithms.dqn import DQNLearner
from warehouse_rl.commands.cli import build_parser, main
from warehouse_rl.common import COLUMNS, read_log
from warehouse_rl.experiments.registry import ALGORITHMS


def train(out, *extra):
    return main(["train", "--case", "1", "--algo", "q", "--episodes", "4", "--seed", "2", "--out", str(out),
                 "--quiet", "--max-cycles", "60", *extra])


def test_train_writes_log_checkpoint_and_config_then_evaluate_reads_them(tmp_path, capsys):
    run = tmp_path / "run"
    assert train(run, "--alpha", "0.5", "--preset", "tuned") == 0
    rows = read_log(run / "episodes.csv")
    assert tuple(rows[0]) == COLUMNS and [r["episode"] for r in rows] == [0, 1, 2, 3]
    assert (run / "checkpoint.npz").is_file()
    record = json.loads((run / "config.json").read_text())
    assert (record["case"], record["algo"], record["episodes"], record["seed"], record["preset"]) == (1, "q", 4, 2,
                                                                                                      "tuned")
    assert record["config"]["alpha"] == 0.5 and record["config"]["init"] == "zeros"
    assert record["options"] == {"alpha": 0.5}
    assert "robot_0" in capsys.readouterr().out
    assert main(["evaluate", "--run", str(run), "--episodes", "2", "--out", str(tmp_path / "eval")]) == 0
    evaluated = read_log(tmp_path / "eval" / "episodes.csv")
    assert [(r["episode"], r["agent"]) for r in evaluated] == [(0, "robot_0"), (1, "robot_0")]


def test_resume_continues_the_run_as_if_in_one_go(tmp_path):
    assert main(["train", "--case", "3", "--algo", "dqn", "--episodes", "6", "--out", str(tmp_path / "whole"),
                 "--quiet", "--max-cycles", "30"]) == 0
    assert main(["train", "--case", "3", "--algo", "dqn", "--episodes", "3", "--out", str(tmp_path / "split"),
                 "--quiet", "--max-cycles", "30"]) == 0
    assert main(["train", "--algo", "dqn", "--episodes", "3", "--out", str(tmp_path / "split"), "--quiet",
                 "--resume"]) == 0
    assert (tmp_path / "whole" / "episodes.csv").read_bytes() == (tmp_path / "split" / "episodes.csv").read_bytes()
    assert json.loads((tmp_path / "split" / "config.json").read_text())["episodes"] == 6


def test_reward_closer_shapes_the_returns(tmp_path):
    assert train(tmp_path / "plain") == 0
    assert train(tmp_path / "shaped", "--reward-closer", "0.5") == 0
    plain, shaped = (read_log(tmp_path / name / "episodes.csv") for name in ("plain", "shaped"))
    assert json.loads((tmp_path / "shaped" / "config.json").read_text())["reward_closer"] == 0.5
    assert [r["return"] for r in plain] != [r["return"] for r in shaped]


def test_observation_option_reaches_the_env_of_training_and_evaluation(tmp_path):
    run = tmp_path / "channels"
    assert main(["train", "--case", "3", "--algo", "dqn", "--episodes", "2", "--out", str(run), "--quiet",
                 "--max-cycles", "20", "--observation", "channels"]) == 0
    record = json.loads((run / "config.json").read_text())
    assert record["observation"] == "channels"
    weights = DQNLearner.load(run / record["checkpoint"], warehouse_env.env(paper_case(3, observation="channels")))
    assert weights.act("robot_0", np.zeros((4, 10, 10), dtype=np.float32)) in range(4)
    assert main(["evaluate", "--run", str(run), "--episodes", "1", "--out", str(tmp_path / "eval")]) == 0
    with pytest.raises(Exception, match="shape|size"):
        DQNLearner.load(run / record["checkpoint"], warehouse_env.env(paper_case(3)))


@pytest.mark.parametrize(("preset", "algo", "given", "expected"), [
    ("tuned", "dqn", None, "channels"),
    ("tuned", "q", None, "local"),
    ("paper", "dqn", None, "paper"),
    ("tuned", "dqn", "paper", "paper"),
])
def test_the_preset_names_the_observation_unless_one_is_given(tmp_path, preset, algo, given, expected):
    run = tmp_path / "run"
    extra = [] if given is None else ["--observation", given]
    assert main(["train", "--case", "3", "--algo", algo, "--preset", preset, "--episodes", "1", "--out", str(run),
                 "--quiet", "--max-cycles", "5", *extra]) == 0
    assert json.loads((run / "config.json").read_text())["observation"] == expected


def _help(command: str) -> str:
    sub = build_parser()._subparsers._group_actions[0].choices[command]
    for action in sub._actions:
        assert action.help, f"{command} option {action.option_strings} has no help"
    return sub.format_help()


def test_help_documents_every_option():
    text = " ".join(_help("train").split())
    for cls in ALGORITHMS.values():
        for field in dataclasses.fields(cls.Config):
            assert f"--{field.name.replace('_', '-')}" in text
    for option in ("--case", "--algo", "--episodes", "--seed", "--preset", "--out", "--reward-closer"):
        assert option in text
    assert "--run" in _help("evaluate")


def test_the_installed_command_runs():
    beside = Path(sys.executable).with_name("warehouse-rl")
    exe = str(beside) if beside.exists() else shutil.which("warehouse-rl")
    assert exe is not None, "warehouse-rl is not installed: pip install -e . puts it beside python"
    result = subprocess.run([exe, "train", "--help"], capture_output=True, text=True, check=True)
    assert "--reward-closer" in result.stdout


@pytest.mark.parametrize(("argv", "message"), [
    (["--episodes", "-1"], "--episodes must be >= 0"),
    (["--epsilon-start", "1.5"], "epsilon_start must be in"),
    (["--batch-size", "8"], "--batch-size do(es) not apply to --algo q"),
])
def test_bad_options_fail_clearly(argv, message, tmp_path, capsys):
    assert train(tmp_path / "run", *argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "run" / "config.json").exists()


@pytest.mark.parametrize("argv", [["--case", "7"], ["--algo", "sarsa"], ["--preset", "fast"]])
def test_unknown_case_algorithm_or_preset_is_refused(argv, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["train", *argv])
    assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_an_existing_run_is_not_overwritten_silently(tmp_path, capsys):
    assert train(tmp_path / "run") == 0
    assert train(tmp_path / "run") == 2
    assert "--resume" in capsys.readouterr().err
    assert train(tmp_path / "run", "--force") == 0
    assert main(["evaluate", "--run", str(tmp_path / "nothing")]) == 2
