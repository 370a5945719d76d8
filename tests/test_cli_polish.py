"""The installed ``warehouse-rl`` reads well: a version, one-line mistakes, plurals, a quiet closed pipe."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import warehouse_env

EXE = str(Path(sys.executable).with_name("warehouse-rl"))


def run(*argv):
    return subprocess.run([EXE, *argv], capture_output=True, text=True, timeout=120)


def test_version():
    result = run("--version")
    assert result.returncode == 0 and result.stdout.strip() == f"warehouse-rl {warehouse_env.__version__}"


def test_a_bad_choice_is_one_line_without_the_usage():
    for argv, command in ((["train", "--case", "7"], "train"), (["sweep", "--algo", "sarsa"], "sweep"),
                          (["nonsense"], "")):
        result = run(*argv)
        lines = result.stderr.strip().splitlines()
        assert result.returncode == 2 and len(lines) == 1, result.stderr
        assert lines[0].startswith(f"warehouse-rl{' ' * bool(command)}{command}: error: ")
        assert "invalid choice" in lines[0] and "--help" in lines[0]


def test_train_offers_only_what_it_can_run():
    result = run("train", "--algo", "dqn-shared")
    assert result.returncode == 2 and "invalid choice: 'dqn-shared'" in result.stderr


def test_plan_speaks_in_plurals_and_stops_quietly_when_the_pipe_closes():
    text = run("plan", "--case", "1").stdout
    assert "1 robot," in text and "(delivers, 0 collisions)" in text and "18 cycles" in text
    reader = subprocess.Popen([EXE, "plan", "--case", "5"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    reader.stdout.close()  # the reader goes away before the command writes (as ``| head`` does)
    _, err = reader.communicate(timeout=120)
    assert reader.returncode == 0 and err == b"", err.decode()


def test_help_reads_without_markup_and_says_its_numbers():
    for command in ("train", "evaluate", "reproduce", "sweep", "plan"):
        text = run(command, "--help").stdout
        assert "``" not in text and ":class:" not in text and ":func:" not in text, command
    train = run("train", "--help").stdout
    assert "default_episodes" not in train and "ppo-shared: 1500" in " ".join(train.split())
    assert "{1,2,3,4,5}" in run("sweep", "--help").stdout


def test_the_summary_says_the_window_it_used(tmp_path):
    result = run("train", "--case", "1", "--algo", "q", "--episodes", "3", "--max-cycles", "20", "--quiet",
                 "--out", str(tmp_path / "run"))
    assert result.returncode == 0, result.stderr
    assert "means over the last 3 episodes" in result.stdout


def test_figures_name_the_robots_as_the_env_does(monkeypatch, tmp_path):
    from warehouse_rl.experiments import analysis, comparison

    rows = [{"agent": f"robot_{i}", "episode": e, "return": float(e + i)} for e in range(1, 121) for i in range(2)]
    legends = []

    def keep_legend(fig, path):
        legends.extend(text.get_text() for ax in fig.axes if ax.get_legend() for text in ax.get_legend().get_texts())
        analysis.pyplot().close(fig)

    monkeypatch.setattr(analysis, "finish_figure", keep_legend)
    monkeypatch.setattr(comparison, "finish_figure", keep_legend)
    analysis.plot_cumulative([rows], tmp_path / "a.png", title="case 2")
    comparison.plot_side_by_side({"paper": [rows]}, tmp_path / "b.png", title="case 2", report=(-1.9, -3.5))
    assert legends == ["robot_0", "robot_1", "robot_0", "report, robot_0: -1.9/episode", "robot_1",
                       "report, robot_1: -3.5/episode"]


def test_train_offers_the_learners_with_an_episode_budget_and_their_defaults():
    from warehouse_rl.defaults import DEFAULT_EPISODES
    from warehouse_rl.experiments.registry import ALGORITHMS

    for name in ALGORITHMS:
        assert getattr(ALGORITHMS[name], "episode_budget", True) == (name in DEFAULT_EPISODES), name
        if name in DEFAULT_EPISODES:
            assert getattr(ALGORITHMS[name], "default_episodes", 1000) == DEFAULT_EPISODES[name], name


def test_the_command_line_is_built_without_the_optional_extras(tmp_path):
    blocker = tmp_path / "sitecustomize.py"  # a core-only install: torch and stable-baselines3 cannot be imported
    blocker.write_text("import sys\nfor name in ('torch', 'stable_baselines3', 'sb3_contrib'):\n"
                       "    sys.modules[name] = None\n")
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path)}
    result = subprocess.run([EXE, "plan", "--case", "1", "--no-frames"], capture_output=True, text=True, env=env,
                            timeout=120)
    assert result.returncode == 0 and "optimum: 8.30" in result.stdout, result.stderr
    result = subprocess.run([EXE, "train", "--case", "1", "--algo", "dqn", "--episodes", "1", "--out",
                             str(tmp_path / "run")], capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 2 and "'train' extra" in result.stderr and "Traceback" not in result.stderr
