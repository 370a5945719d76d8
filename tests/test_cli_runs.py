"""The installed ``warehouse-rl`` never loses a run: refusals, one-line errors, clean stops, exact resume.

Every case runs the command in a subprocess, as a user would, and checks the
exit code, that an error is one ``warehouse-rl COMMAND: error: ...`` line
naming the file or option, and that no byte of an earlier run changed.
"""

from __future__ import annotations

import hashlib
import json
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXE = str(Path(sys.executable).with_name("warehouse-rl"))
TRAIN_Q = ["train", "--case", "1", "--algo", "q", "--max-cycles", "40", "--quiet"]


def cli(*argv, check_ok=False):
    result = subprocess.run([EXE, *map(str, argv)], capture_output=True, text=True, timeout=300)
    if check_ok:
        assert result.returncode == 0, result.stderr
    return result


def snapshot(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` and the hash of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def one_error_line(result, command: str, *needles: str) -> str:
    assert result.returncode == 2, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"warehouse-rl {command}: error: "), lines[0]
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def q_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("q") / "run"
    cli(*TRAIN_Q, "--episodes", "6", "--out", run, check_ok=True)
    return run


def test_train_refuses_a_folder_with_an_interrupted_run(tmp_path):
    (tmp_path / "episodes.csv").write_text("episode,agent,return,moves,collisions,delivered,truncated\n0,robot_0,1")
    before = snapshot(tmp_path)
    one_error_line(cli(*TRAIN_Q, "--episodes", "2", "--out", tmp_path), "train", "episodes.csv", "--resume",
                   "--force")
    assert snapshot(tmp_path) == before


def test_train_into_a_file_and_plan_of_a_folder_are_one_line(tmp_path):
    (tmp_path / "file").write_text("mine")
    one_error_line(cli(*TRAIN_Q, "--out", tmp_path / "file"), "train", str(tmp_path / "file"), "not a folder")
    one_error_line(cli("plan", "--map", tmp_path), "plan", str(tmp_path), "folder")
    assert (tmp_path / "file").read_text() == "mine"


def test_evaluate_never_writes_over_the_run_or_an_earlier_evaluation(q_run):
    before = snapshot(q_run)
    one_error_line(cli("evaluate", "--run", q_run, "--out", q_run), "evaluate", "holds a training run")
    assert snapshot(q_run) == before
    cli("evaluate", "--run", q_run, check_ok=True)
    evaluated = snapshot(q_run)
    assert set(evaluated) - set(before) == {"evaluation/episodes.csv"}
    one_error_line(cli("evaluate", "--run", q_run, "--episodes", "2"), "evaluate", "evaluation", "--force")
    assert snapshot(q_run) == evaluated
    cli("evaluate", "--run", q_run, "--episodes", "2", "--force", check_ok=True)
    assert len((q_run / "evaluation" / "episodes.csv").read_text().splitlines()) == 3


def _copy_run(q_run: Path, to: Path) -> Path:
    to.mkdir()
    for path in q_run.glob("*"):
        if path.is_file():
            (to / path.name).write_bytes(path.read_bytes())
    return to


@pytest.mark.parametrize(("change", "needles"), [
    (lambda c: {k: v for k, v in c.items() if k != "algo"}, ['lacks the entry "algo"']),
    (lambda c: [1, 2], ["holds a JSON list"]),
    (lambda c: {**c, "checkpoint": None}, ['"checkpoint" must be']),
    (lambda c: json.dumps(c)[:40], ["is not valid JSON"]),
])
def test_a_damaged_config_json_is_one_line_naming_it(q_run, tmp_path, change, needles):
    run = _copy_run(q_run, tmp_path / "run")
    changed = change(json.loads((run / "config.json").read_text()))
    (run / "config.json").write_text(changed if isinstance(changed, str) else json.dumps(changed))
    before = snapshot(run)
    one_error_line(cli("evaluate", "--run", run), "evaluate", str(run / "config.json"), *needles)
    one_error_line(cli("train", "--resume", "--out", run), "train", str(run / "config.json"), *needles)
    assert snapshot(run) == before


@pytest.mark.parametrize("algo", ["q", "dqn"])
def test_a_damaged_checkpoint_is_one_line_naming_it(tmp_path, algo):
    run = tmp_path / "run"
    cli("train", "--case", "3", "--algo", algo, "--episodes", "2", "--max-cycles", "20", "--quiet", "--out", run,
        check_ok=True)
    checkpoint = run / json.loads((run / "config.json").read_text())["checkpoint"]
    good = checkpoint.read_bytes()
    rng = random.Random(algo)
    damaged = {"random bytes": rng.randbytes(len(good)), "truncated": good[: len(good) // 2]}
    for k in range(4):
        flipped = bytearray(good)
        for _ in range(8):
            flipped[rng.randrange(len(good))] ^= 0xFF
        damaged[f"flipped {k}"] = bytes(flipped)
    for name, data in damaged.items():
        checkpoint.write_bytes(data)
        result = cli("evaluate", "--run", run, "--force")
        if result.returncode == 0:  # bytes of a weight flipped: still a checkpoint
            continue
        line = one_error_line(result, "evaluate", str(checkpoint))
        assert "allow_pickle" not in line and "Traceback" not in result.stderr, name
    assert "Traceback" not in cli("evaluate", "--run", run, "--force").stderr


def _lines(path: Path) -> int:
    try:
        return len(path.read_bytes().splitlines())
    except FileNotFoundError:
        return 0


def _wait_for(proc, path: Path, lines: int, limit: float = 120.0) -> None:
    start = time.monotonic()
    while _lines(path) < lines:
        assert proc.poll() is None, "the run ended before it could be interrupted: give it more episodes"
        assert time.monotonic() - start < limit
        time.sleep(0.02)


def _checkpoint_state(path: Path):
    if path.suffix == ".pt":
        import torch

        return torch.load(path, weights_only=True)
    import numpy as np

    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _assert_same(a, b, where="checkpoint"):
    import numpy as np

    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif hasattr(a, "numpy") or isinstance(a, np.ndarray):
        assert np.array_equal(np.asarray(a), np.asarray(b)), where
    else:
        assert a == b, where


@pytest.mark.parametrize("algo", ["q", "dqn"])
def test_a_run_killed_at_a_random_episode_resumes_to_the_uninterrupted_run(tmp_path, algo):
    episodes, every = (240 if algo == "q" else 60), 7  # q's episodes are short: more of them, to kill it mid-way
    argv = ["train", "--case", "3", "--algo", algo, "--episodes", episodes, "--max-cycles", "30", "--quiet",
            "--checkpoint-every", every, "--seed", "3"]
    cli(*argv, "--out", tmp_path / "whole", check_ok=True)
    run = tmp_path / "killed"
    kill_at = random.Random(f"kill {algo}").randrange(every + 1, episodes // 2)
    proc = subprocess.Popen([EXE, *map(str, argv), "--out", str(run)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    _wait_for(proc, run / "episodes.csv", 1 + 2 * kill_at)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _lines(run / "episodes.csv") < 1 + 2 * episodes, "killed before the end"
    cli("train", "--resume", "--out", run, "--quiet", check_ok=True)
    assert (run / "episodes.csv").read_bytes() == (tmp_path / "whole" / "episodes.csv").read_bytes()
    suffix = ".npz" if algo == "q" else ".pt"
    _assert_same(_checkpoint_state(run / f"checkpoint{suffix}"),
                 _checkpoint_state(tmp_path / "whole" / f"checkpoint{suffix}"))


def test_ctrl_c_stops_training_with_a_checkpoint_that_matches_the_log(tmp_path):
    run = tmp_path / "run"
    proc = subprocess.Popen([EXE, *TRAIN_Q, "--episodes", "100000", "--checkpoint-every", "0", "--out", str(run)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(proc, run / "episodes.csv", 20)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "continue with: warehouse-rl train --resume --out" in out
    record = json.loads((run / "config.json").read_text())
    logged = _lines(run / "episodes.csv") - 1
    assert record["episodes_done"] == logged == int(_checkpoint_state(run / "checkpoint.npz")["meta"].item()
                                                     .split('"episodes_done": ')[1].split(",")[0])
    result = cli("train", "--resume", "--out", run, "--episodes", "3", "--quiet", check_ok=True)
    assert _lines(run / "episodes.csv") - 1 == logged + 3, result.stdout


REPRODUCE = ["reproduce", "--cases", "1,2", "--seeds", "1", "--max-cycles", "60", "--jobs", "2", "--trainer", "q"]


def test_reproduce_refuses_to_redo_a_folder_and_resumes_an_interrupted_one(tmp_path):
    whole, stopped = tmp_path / "whole", tmp_path / "stopped"
    cli(*REPRODUCE, "--episodes", "1500", "--quiet", "--out", whole, check_ok=True)
    before = snapshot(whole)
    one_error_line(cli(*REPRODUCE, "--episodes", "1500", "--quiet", "--out", whole), "reproduce", "--resume",
                   "--force")
    assert snapshot(whole) == before
    proc = subprocess.Popen([EXE, *REPRODUCE, "--episodes", "1500", "--out", str(stopped)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    _wait_for(proc, stopped / "case1-q" / "seed0" / "episodes.csv", 200)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "leaked" not in err and "--resume" in err
    assert not (stopped / "table4.md").exists()
    cli(*REPRODUCE, "--episodes", "1500", "--quiet", "--out", stopped, "--resume", check_ok=True)
    for case in ("case1-q", "case2-q"):
        assert (stopped / case / "seed0" / "episodes.csv").read_bytes() == \
            (whole / case / "seed0" / "episodes.csv").read_bytes()


def test_sweep_with_another_grid_does_not_replace_the_first(tmp_path):
    sweep = ["sweep", "--algo", "q", "--case", "1", "--seeds", "1", "--episodes", "3", "--max-cycles", "20",
             "--jobs", "1", "--quiet", "--out", tmp_path]
    cli(*sweep, "--grid", "gamma=0.9", check_ok=True)
    before = snapshot(tmp_path)
    one_error_line(cli(*sweep, "--grid", "gamma=0.5"), "sweep", "--resume", "--force")
    one_error_line(cli(*sweep, "--grid", "gamma=0.5", "--resume"), "sweep", "other settings", "gamma")
    assert snapshot(tmp_path) == before


def test_evaluate_writes_the_first_episode_as_a_gif_and_never_over_one(q_run, tmp_path):
    from PIL import Image

    from warehouse_rl.common import read_log

    out, gif, page = tmp_path / "eval", tmp_path / "episode.gif", tmp_path / "episode.html"
    cli("evaluate", "--run", q_run, "--out", out, "--gif", gif, "--html", page, check_ok=True)
    assert page.read_text().startswith("<!doctype html>")
    (row,) = read_log(out / "episodes.csv")
    with Image.open(gif) as image:
        assert image.n_frames == row["moves"] + 1, "one frame at the start and one per cycle of the one robot"
        assert image.size == (10 * 32, 10 * 32 + 18)
    before = gif.read_bytes()
    one_error_line(cli("evaluate", "--run", q_run, "--out", tmp_path / "again", "--gif", gif), "evaluate",
                   str(gif), "--force")
    one_error_line(cli("evaluate", "--run", q_run, "--out", tmp_path / "png", "--gif", tmp_path / "x.png"),
                   "evaluate", ".gif")
    one_error_line(cli("evaluate", "--run", q_run, "--out", tmp_path / "h", "--html", tmp_path / "x.htm"),
                   "evaluate", ".html")
    assert gif.read_bytes() == before


def test_evaluate_parallel_plays_the_parallel_env_and_refuses_a_replay(q_run, tmp_path):
    from warehouse_rl.commands.helpers import make_env
    from warehouse_rl.common import read_log
    from warehouse_rl.experiments.registry import learner_class
    from warehouse_rl.experiments.runs import read_run_config

    cli("evaluate", "--run", q_run, "--out", tmp_path / "p", "--episodes", "2", "--parallel", check_ok=True)
    saved = read_run_config(q_run / "config.json")
    learner = learner_class(saved["algo"]).load(q_run / saved["checkpoint"],
                                                make_env(saved["case"], saved["reward_closer"], saved["max_cycles"],
                                                         saved["observation"]))
    expected = learner.evaluate(2, seed=0, parallel=True)
    assert [(r["agent"], r["return"], r["moves"]) for r in read_log(tmp_path / "p" / "episodes.csv")] == \
        [(r["agent"], r["return"], r["moves"]) for r in expected]
    one_error_line(cli("evaluate", "--run", q_run, "--out", tmp_path / "g", "--parallel", "--gif", tmp_path / "x.gif"),
                   "evaluate", "--parallel")
