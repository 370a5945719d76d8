"""Run folders: atomic writes, refusing to overwrite, logs cut back to their checkpoint, bit-exact resume."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

import warehouse_env
from warehouse_rl.algorithms.tabular_q import QLearner
from warehouse_rl.common import COLUMNS, read_log
from warehouse_rl.experiments.runs import read_run_config, refuse_existing, train_to, trim_log
from warehouse_rl.files import atomic_file, write_text


def test_a_failed_write_leaves_the_previous_file_whole(tmp_path):
    path = tmp_path / "result.json"
    write_text(path, "old")
    with pytest.raises(RuntimeError), atomic_file(path, "w") as f:
        f.write("half of the new")
        raise RuntimeError("killed mid-write")
    assert path.read_text() == "old"
    assert os.listdir(tmp_path) == ["result.json"], "no temporary file is left behind"
    write_text(path, "new")
    assert path.read_text() == "new" and oct(path.stat().st_mode & 0o777) != oct(0o600)


def test_existing_files_are_refused_without_force_or_resume(tmp_path):
    (tmp_path / "episodes.csv").write_text("x")
    with pytest.raises(ValueError, match="already holds episodes.csv: pass --resume to continue, --force"):
        refuse_existing(tmp_path, ["episodes.csv", "checkpoint.*"], force=False, resume=False)
    with pytest.raises(ValueError, match="pass --force to replace them, or give another --out"):
        refuse_existing(tmp_path, ["episodes.csv"], force=False, resume=None)
    assert refuse_existing(tmp_path, ["episodes.csv"], force=True, resume=False) == [tmp_path / "episodes.csv"]
    assert refuse_existing(tmp_path / "new", ["episodes.csv"], force=False, resume=False) == []
    with pytest.raises(ValueError, match="is a file, not a folder"):
        refuse_existing(tmp_path / "episodes.csv", ["x"], force=True, resume=False)


def _log(path, episodes, tail=""):
    lines = [",".join(COLUMNS)] + [f"{e},robot_0,1.0,3,0,1,0" for e in range(episodes)]
    path.write_text("\n".join(lines) + "\n" + tail)


def test_trim_log_keeps_exactly_the_checkpoint_episodes(tmp_path):
    path = tmp_path / "episodes.csv"
    _log(path, 7, tail="7,robot_0,1.")  # a last row that a killed process left unfinished
    trim_log(path, 5)
    assert [r["episode"] for r in read_log(path)] == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="holds 5 of the 6 episodes"):
        trim_log(path, 6)
    trim_log(path, 0)
    assert path.read_text() == ",".join(COLUMNS) + "\n"


@pytest.mark.parametrize(("text", "message"), [
    ("[1, 2]", "holds a JSON list, not the object"),
    ('{"algo": "q"', "is not valid JSON"),
    ("{}", 'lacks the entry "algo"'),
])
def test_a_bad_run_config_names_the_file_and_the_fault(tmp_path, text, message):
    path = tmp_path / "config.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        read_run_config(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_a_null_or_nested_checkpoint_name_is_refused(tmp_path):
    good = {"algo": "q", "case": 1, "episodes": 3, "seed": 0, "reward_closer": 0.0, "max_cycles": 50,
            "observation": "paper", "checkpoint": "checkpoint.npz", "config": {}}
    path = tmp_path / "config.json"
    path.write_text(json.dumps(good))
    assert read_run_config(path) == good
    for bad in (None, "../elsewhere.npz", ""):
        path.write_text(json.dumps({**good, "checkpoint": bad}))
        with pytest.raises(ValueError, match='"checkpoint" must be'):
            read_run_config(path)


def test_checkpoints_on_the_way_continue_exactly(tmp_path):
    """Stopping at any checkpoint and going on from it gives the log and tables of one whole run."""
    def env():
        return warehouse_env.env(warehouse_env.paper_case(3, max_cycles=40))

    whole = QLearner(env(), seed=4)
    assert train_to(whole, 9, checkpoint=tmp_path / "whole.npz", log=tmp_path / "whole.csv", checkpoint_every=0,
                    should_stop=lambda: False)
    calls = []
    part = QLearner(env(), seed=4)
    stopped = train_to(part, 9, checkpoint=tmp_path / "part.npz", log=tmp_path / "part.csv", checkpoint_every=2,
                       should_stop=lambda: part.episodes_done == 5, on_checkpoint=lambda: calls.append(
                           part.episodes_done))
    assert not stopped and calls == [2, 4, 5]
    assert len(read_log(tmp_path / "part.csv")) == 5 * 2
    again = QLearner.load(tmp_path / "part.npz", env())
    assert train_to(again, 9, checkpoint=tmp_path / "part.npz", log=tmp_path / "part.csv", checkpoint_every=2,
                    should_stop=lambda: False)
    assert (tmp_path / "part.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    for ours, theirs in zip(again.tables, whole.tables):
        assert ours.keys() == theirs.keys()
        assert all(np.array_equal(ours[k], theirs[k]) for k in ours)
