"""The fidelity study's readings of Table II, the learners' options it needs, and the side-by-side table."""

from __future__ import annotations

import json

import pytest

import warehouse_env
from warehouse_rl.algorithms.tabular_q import QConfig, QLearner
from warehouse_rl.commands.cli import build_parser, main
from warehouse_rl.commands.reproduce import preset_specs, run_plan, shared_runs
from warehouse_rl.common import read_log
from warehouse_rl.experiments.analysis import REPORT_TABLE_IV
from warehouse_rl.experiments.comparison import side_by_side_markdown


def q_log(tmp_path, name, episodes=4, **fields):
    env = warehouse_env.env(warehouse_env.paper_case(1, max_cycles=60))
    learner = QLearner(env, QConfig(**fields), seed=3)
    learner.learn(episodes, log=tmp_path / f"{name}.csv", progress=False)
    return learner, read_log(tmp_path / f"{name}.csv")


def test_epsilon_decays_once_per_episode_when_asked(tmp_path):
    per_step, _ = q_log(tmp_path, "step")
    per_episode, _ = q_log(tmp_path, "episode", epsilon_per="episode")
    assert per_step.epsilon[0] == pytest.approx(max(0.01, 0.9 * 0.995 ** int(per_step.steps[0])))
    assert per_episode.epsilon[0] == pytest.approx(0.9 * 0.995 ** 4)
    assert per_episode.steps[0] > 4


def test_greedy_after_changes_only_the_episodes_after_it(tmp_path):
    explore = {"epsilon_start": 1.0, "epsilon_min": 1.0}
    _, plain = q_log(tmp_path, "plain", episodes=5, **explore)
    _, greedy = q_log(tmp_path, "greedy", episodes=5, greedy_after=3, **explore)
    assert [r for r in greedy if r["episode"] < 3] == [r for r in plain if r["episode"] < 3]
    assert [r for r in greedy if r["episode"] >= 3] != [r for r in plain if r["episode"] >= 3]


@pytest.mark.parametrize(("fields", "message"), [
    ({"epsilon_per": "cycle"}, "unknown epsilon_per 'cycle'"),
    ({"greedy_after": -1}, "greedy_after must be >= 0"),
])
def test_bad_schedule_options_fail_clearly(fields, message):
    with pytest.raises((ValueError, TypeError), match=message):
        QConfig(**fields)


def test_the_study_crosses_every_reading(load_benchmark):
    fidelity = load_benchmark("fidelity")
    assert len(fidelity.points("q", {})) == 64
    dqn = fidelity.points("dqn", fidelity.parse_fixed(["per_sample=False", "max_cycles=500"]))
    assert len(dqn) == 8 and all(p["per_sample"] is False and p["max_cycles"] == 500 for p in dqn)
    with pytest.raises(SystemExit, match="the readings are 0.001, 0.01, 0.1, 0.5"):
        fidelity.points("q", {"alpha": "0.2"})
    with pytest.raises(SystemExit, match="FACTOR one of"):
        fidelity.parse_fixed(["speed=1"])


def test_a_reading_becomes_its_run(load_benchmark, tmp_path):
    fidelity = load_benchmark("fidelity")
    point = {"epsilon_per": "episode", "alpha": 0.5, "init": "zeros", "max_cycles": fidelity.NO_LIMIT,
             "last": "greedy"}
    spec = fidelity.spec_of(2, point, seed=4, episodes=1000, window=100, out=tmp_path)
    config = spec.learner_config
    assert (config.epsilon_per, config.alpha, config.init, config.greedy_after) == ("episode", 0.5, "zeros", 900)
    assert spec.env_config.max_cycles == fidelity.NO_LIMIT and spec.eval_episodes == 0 and spec.seed == 4


def test_a_dqn_reading_becomes_its_run(load_benchmark, tmp_path):
    fidelity = load_benchmark("fidelity")
    point = {"epsilon_per": "episode", "target_sync": 500, "per_sample": False, "max_cycles": 500, "last": "floor"}
    spec = fidelity.spec_of(3, point, seed=2, episodes=1000, window=100, out=tmp_path)
    config = spec.learner_config
    assert spec.algorithm == "dqn" and spec.env_config.n_robots == 2 and spec.env_config.max_cycles == 500
    readings = (config.epsilon_per, config.target_sync, config.per_sample, config.greedy_after)
    assert readings == ("episode", 500, False, 0)
    name = "epsilon_per=episode-target_sync=500-per_sample=False-max_cycles=500-last=floor"
    assert spec.out == tmp_path / "case3" / name / "seed2"


def test_distance_to_table_iv_weighs_a_move_a_tenth(load_benchmark):
    fidelity = load_benchmark("fidelity")
    report = REPORT_TABLE_IV[1]
    exact = {"robot_0": {m: report[m][0] for m in ("return", "moves", "collisions")}}
    assert fidelity.distance(exact, 1) == 0.0
    off = {"robot_0": {"return": 7.3, "moves": 28.0, "collisions": 0.5}}
    assert fidelity.distance(off, 1) == pytest.approx(1.0 + 1.0 + 0.5)


def test_the_study_writes_its_table(load_benchmark, tmp_path, capsys):
    fidelity = load_benchmark("fidelity")
    out = tmp_path / "fid"
    argv = ["--cases", "1", "--seeds", "1", "--episodes", "4", "--window", "2", "--jobs", "1", "--quiet",
            "--fix", "epsilon_per=step", "alpha=0.5", "init=zeros", "max_cycles=500", "--out", str(out)]
    assert fidelity.main(argv) == 0
    scores = json.loads((out / "fidelity.json").read_text())
    assert sorted(s["point"]["last"] for s in scores) == ["floor", "greedy"]
    assert (out / "fidelity.md").read_text().count("| step | 0.5 | zeros | 500 |") == 2
    with pytest.raises(SystemExit, match="--resume"):
        fidelity.main(argv)


def summary(case, algorithm, rewards):
    agents = [f"robot_{k}" for k in range(len(rewards))]
    spread = {"mean": 0.0, "sd": 0.0, "n": 2}
    return {"case": case, "algorithm": algorithm, "agents": agents, "optimum": [8.3] * len(agents),
            "last": {a: {"return": {**spread, "mean": r}, "moves": spread, "collisions": spread}
                     for a, r in zip(agents, rewards)}}


def test_side_by_side_puts_the_report_first_and_the_optimum_last():
    table = side_by_side_markdown({"paper": [summary(3, "dqn", [1.0, 2.0])],
                                   "tuned": [summary(3, "dqn", [8.25, 8.3])]})
    lines = table.splitlines()
    assert lines[0].startswith("| case | trainer | agent | report | paper: Table II as printed | tuned: tuned |")
    assert lines[2] == "| 3 | dqn | 1 | 7.40 | 1.00 ± 0.00 | 8.25 ± 0.00 | 8.30 | 2 / 2 |"
    partial = side_by_side_markdown({"paper": [summary(1, "q", [1.0])], "tuned": []}).splitlines()
    assert partial[2] == "| 1 | q | 1 | 8.30 | 1.00 ± 0.00 | - | 8.30 | 2 / 0 |"


def test_reproduce_rejects_an_unknown_preset_before_training(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--preset", "paper,fast"]) == 2
    assert "--preset takes presets from paper, report, tuned" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_reproduce_runs_presets_side_by_side(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "main"
    argv = ["reproduce", "--out", str(out), "--preset", "paper,tuned", "--cases", "1", "--seeds", "1",
            "--episodes", "6", "--window", "3", "--max-cycles", "30", "--jobs", "2", "--quiet"]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["presets"] == ["paper", "tuned"]
    for preset in ("paper", "tuned"):
        run = summary["cases"][preset][0]["per_run"][0]
        assert run["log"] == str(out / preset / "case1-q" / "seed0" / "episodes.csv")
        assert (out / preset / "table4.md").exists()
    table = (out / "table4.md").read_text()
    assert "| 1 | q | 1 | 8.30 |" in table and "## Per seed" in table
    assert (out / "figure_case1.png").read_bytes()[:4] == b"\x89PNG"
    assert main(argv) == 2


def test_presets_that_give_a_case_the_same_run_share_it(tmp_path):
    args = build_parser().parse_args(["reproduce", "--seeds", "1"])
    plan = run_plan([1, 3], "table3")
    specs = shared_runs({p: preset_specs(args, p, plan, tmp_path / p, {1: 1, 3: 1}) for p in ("paper", "report")})
    assert specs["report"][3, "dqn"][0] is specs["paper"][3, "dqn"][0]
    assert specs["report"][1, "q"][0].out == tmp_path / "report" / "case1-q" / "seed0"
