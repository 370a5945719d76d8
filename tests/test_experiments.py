"""The experiment tools: aggregation over seeds, Table IV, figures, ``reproduce`` and ``sweep``.

Budgets are tiny (a few episodes); what is checked is the bookkeeping, not
learning quality, which the benchmarks and docs/results.md measure.
"""

from __future__ import annotations

import json
import math

import pytest

from warehouse_env import WarehouseConfig, paper_case
from warehouse_rl.commands.cli import main
from warehouse_rl.common import EpisodeLog, read_log
from warehouse_rl.experiments import analysis
from warehouse_rl.experiments.runs import Stopped


def write_log(path, returns_by_agent, moves=20, collisions=None):
    """A handmade episodes.csv: ``returns_by_agent[agent][e]`` is the return of episode e + 1."""
    with EpisodeLog(path) as log:
        agents = list(returns_by_agent)
        for e in range(len(returns_by_agent[agents[0]])):
            log.write(
                {
                    "episode": e + 1,
                    "agent": a,
                    "return": returns_by_agent[a][e],
                    "moves": moves + e,
                    "collisions": (collisions or {}).get(a, [0] * (e + 1))[e],
                    "delivered": 1,
                    "truncated": 0,
                }
                for a in agents
            )
    return read_log(path)


def test_last_window_means_use_only_the_last_episodes(tmp_path):
    rows = write_log(
        tmp_path / "episodes.csv",
        {"robot_0": [-50.0, 1.0, 2.0, 3.0], "robot_1": [0.0, 0.0, 4.0, 8.0]},
        collisions={"robot_0": [9, 1, 0, 2], "robot_1": [0, 0, 0, 0]},
    )
    means = analysis.last_window_means(rows, window=3)
    assert list(means) == ["robot_0", "robot_1"]
    assert means["robot_0"] == {"return": 2.0, "moves": 22.0, "collisions": 1.0}
    assert means["robot_1"]["return"] == 4.0
    assert analysis.last_window_means(rows, window=100)["robot_0"]["return"] == pytest.approx(-44 / 4)


def test_aggregate_gives_mean_and_sample_sd_over_seeds():
    runs = [{"robot_0": {"return": r}} for r in (7.0, 8.0, 9.0)]
    agg = analysis.aggregate(runs)
    assert agg["robot_0"]["return"] == {"mean": 8.0, "sd": 1.0, "n": 3}
    assert analysis.spread([5.0])["sd"] == 0.0
    with pytest.raises(ValueError, match="agents"):
        analysis.aggregate([{"robot_0": {"return": 1.0}}, {"robot_1": {"return": 1.0}}])


def test_optimum_is_8_3_per_robot_on_the_preset_map():
    best, source = analysis.optimum_returns(paper_case(5))
    assert best == pytest.approx([8.3] * 4)
    assert source in ("planner", "shortest paths")


def test_shortest_path_optimum_follows_the_map_and_rewards():
    config = WarehouseConfig.from_ascii("A . # a\n. . . .", reward_move=-1.0)
    best, _ = analysis.optimum_returns(config)
    assert best == pytest.approx([10.0 - 1.0 * 4])


def test_reached_optimum_needs_delivery_the_optimum_and_no_collision():
    ok = {"return": 8.3, "collisions": 0, "delivered": 1}
    assert analysis.reached_optimum([ok], [8.3])
    assert not analysis.reached_optimum([{**ok, "collisions": 1}], [8.3])
    assert not analysis.reached_optimum([{**ok, "return": 8.2}], [8.3])
    assert not analysis.reached_optimum([{**ok, "delivered": 0}], [8.3])


def test_episodes_to_reach_uses_the_trailing_mean(tmp_path):
    rows = write_log(tmp_path / "e.csv", {"robot_0": [0.0, 0.0, 8.0, 8.0, 8.0], "robot_1": [8.0] * 5})
    # per-episode means 4, 4, 8, 8, 8; trailing mean of 2: 4, 4, 6, 8, 8
    assert analysis.episodes_to_reach(rows, 7.9, window=2) == 4
    assert analysis.episodes_to_reach(rows, 8.5, window=2) is None


def test_table_iv_puts_ours_beside_the_report(tmp_path):
    rows = write_log(tmp_path / "e.csv", {"robot_0": [8.3] * 3})
    last = analysis.aggregate([analysis.last_window_means(rows), analysis.last_window_means(rows)])
    summary = {"case": 1, "algorithm": "q", "agents": ["robot_0"], "optimum": [8.3], "last": last}
    table = analysis.table_iv_markdown([summary])
    line = table.splitlines()[2]
    assert line.startswith("| 1 | q | 2 | 1 | 8.30 | 8.30 ± 0.00 | 8.30 | 100% | 21.00 ± 0.00 | 18.00 |")
    other = analysis.table_iv_markdown([{**summary, "algorithm": "dqn"}]).splitlines()[2]
    assert "| 8.30 ± 0.00 | - |" in other
    two = {**summary, "case": 2, "algorithm": "dqn", "agents": ["robot_0", "robot_1"], "optimum": [8.3, 8.3],
           "last": {"robot_0": last["robot_0"], "robot_1": last["robot_0"]}}
    rows = analysis.table_iv_markdown([two]).splitlines()
    assert rows[2].startswith("| 2 (report: case 3) | dqn | 2 | 1 | 8.30 | 8.30 ± 0.00 | 7.40 |")
    assert "| 7.60 |" in rows[3]


def test_both_trainers_run_each_warehouse_once():
    from warehouse_rl.commands.reproduce import run_plan

    plan = run_plan([1, 2, 3, 4, 5], "both")
    assert plan == [(1, "q"), (1, "dqn"), (2, "q"), (3, "dqn"), (4, "dqn"), (4, "q"), (5, "dqn"), (5, "q")]
    assert run_plan([2], "both") == [(2, "q"), (2, "dqn")]


def test_report_table_iv_has_one_value_per_agent_of_each_case():
    robots = {1: 1, 2: 2, 3: 2, 4: 4, 5: 4}
    for case, metrics in analysis.REPORT_TABLE_IV.items():
        assert set(metrics) == set(analysis.METRICS)
        assert all(len(v) == robots[case] for v in metrics.values())


def test_plot_cumulative_writes_a_png(tmp_path):
    pytest.importorskip("matplotlib")
    logs = [write_log(tmp_path / f"{s}.csv", {"robot_0": [1.0, 2.0, 3.0]}) for s in range(2)]
    assert analysis.cumulative_returns(logs[0])["robot_0"].tolist() == [1.0, 3.0, 6.0]
    path = analysis.plot_cumulative(logs, tmp_path / "fig.png", title="t", optimum=[8.3])
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_reproduce_writes_tables_figures_and_logs(tmp_path):
    pytest.importorskip("torch")
    out = tmp_path / "rep"
    code = main(["reproduce", "--out", str(out), "--cases", "1,3", "--seeds", "1", "--episodes", "20",
                 "--window", "10", "--max-cycles", "30", "--jobs", "2", "--quiet"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [(c["case"], c["algorithm"]) for c in summary["cases"]] == [(1, "q"), (3, "dqn")]
    for case in summary["cases"]:
        assert case["optimum"] == pytest.approx([8.3] * len(case["agents"]))
        run = case["per_run"][0]
        rows = read_log(run["log"])
        assert len(rows) == 20 * len(case["agents"])
        expected = analysis.last_window_means(rows, 10)
        for agent in case["agents"]:
            assert run["last"][agent] == pytest.approx(expected[agent])
        assert max(r["moves"] for r in rows) <= 30
        assert case["last"]["robot_0"]["return"]["mean"] == pytest.approx(expected["robot_0"]["return"])
        assert set(run["greedy"]) == set(case["agents"])
    for name in ("table4.md", "figure_case1.png", "figure_case3.png"):
        assert (out / name).stat().st_size > 0
    assert "| 3 | dqn | 1 | 2 |" in (out / "table4.md").read_text()


def test_reproduce_rejects_an_unknown_case_before_training(tmp_path, capsys):
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--cases", "1,6"]) == 2
    assert "unknown case(s) [6]" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_sweep_runs_a_two_point_grid(tmp_path):
    out = tmp_path / "sweep"
    code = main(["sweep", "--algo", "q", "--case", "1", "--grid", "gamma=0.9,0.99", "--seeds", "1",
                 "--episodes", "5", "--window", "5", "--max-cycles", "40", "--jobs", "1", "--out", str(out),
                 "--quiet"])
    assert code == 0
    lines = (out / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("point,gamma,reward_mean")
    assert sorted(line.split(",")[1] for line in lines[1:]) == ["0.9", "0.99"]
    data = json.loads((out / "sweep.json").read_text())
    for point in data["points"]:
        rows = read_log(out / f"point{point['point']}" / "seed0" / "episodes.csv")
        assert point["reward"]["mean"] == pytest.approx(analysis.last_window_means(rows, 5)["robot_0"]["return"])
        assert not math.isnan(point["collisions"]["mean"])
    assert (out / "sweep.png").stat().st_size > 0
    assert "gamma" in (out / "sweep.md").read_text()


def test_sweep_trains_on_the_observation_asked_for(tmp_path):
    logs = {}
    for observation in ("paper", "channels"):
        out = tmp_path / observation
        assert main(["sweep", "--algo", "dqn", "--case", "3", "--grid", "hidden=8", "--seeds", "1",
                     "--episodes", "2", "--window", "2", "--max-cycles", "15", "--jobs", "1", "--out", str(out),
                     "--quiet", "--observation", observation]) == 0
        logs[observation] = (out / "point0" / "seed0" / "episodes.csv").read_text()
    assert logs["paper"] != logs["channels"]


def test_sweep_rejects_a_field_the_trainer_does_not_have(tmp_path, capsys):
    assert main(["sweep", "--algo", "q", "--grid", "no_such_field=1,2", "--out", str(tmp_path / "s")]) == 2
    assert "not a field of" in capsys.readouterr().err


def test_scaling_layout_mirrors_spawns_through_the_centre(load_benchmark):
    module = load_benchmark("scaling_study")
    config = module.opposite_layout(10, 8)
    assert config.spawns[:4] == ((0, 0), (0, 9), (9, 0), (9, 9))
    assert config.goals[:4] == ((9, 9), (9, 0), (0, 9), (0, 0))
    assert config.spawns[4] == (0, 5) and config.goals[4] == (9, 4)
    best, _ = analysis.optimum_returns(config, planner=False)
    assert best == pytest.approx([8.3] * 4 + [9.1] * 4)
    with pytest.raises(ValueError, match="1 to 8 robots"):
        module.opposite_layout(10, 9)


def test_resume_keeps_finished_runs_of_the_same_spec_only(tmp_path, capsys):
    out = tmp_path / "rep"

    def command(episodes, again="--resume"):
        return ["reproduce", "--out", str(out), "--cases", "1", "--seeds", "1", "--episodes", str(episodes),
                "--max-cycles", "30", "--jobs", "1", "--quiet", again]

    assert main(command(5)) == 0
    result_file = out / "case1-q" / "seed0" / "result.json"
    saved = json.loads(result_file.read_text())
    saved["result"]["seconds"] = -1.0
    result_file.write_text(json.dumps(saved))
    assert main(command(5)) == 0
    assert json.loads((out / "summary.json").read_text())["cases"][0]["per_run"][0]["seconds"] == -1.0
    capsys.readouterr()
    assert main(command(6)) == 2
    assert "holds a run of other settings (episodes: 5 -> 6)" in capsys.readouterr().err
    assert main(command(6, "--force")) == 0
    rerun = json.loads((out / "summary.json").read_text())["cases"][0]["per_run"][0]
    assert rerun["seconds"] >= 0 and len(read_log(rerun["log"])) == 6
    rerun_result = out / "case1-q" / "seed0" / "result.json"
    rerun_result.unlink()
    tables_only = ["reproduce", "--out", str(out), "--cases", "1,2", "--seeds", "1", "--episodes", "6",
                   "--max-cycles", "30", "--tables-only"]
    assert main(tables_only) == 0
    (case,) = json.loads((out / "summary.json").read_text())["cases"]
    assert case["greedy"] is None and case["per_run"][0]["last"] == rerun["last"]
    assert "no greedy evaluation" in (out / "table4.md").read_text()


@pytest.mark.parametrize("name", ["scaling_study", "fidelity"])
def test_a_stopped_study_exits_130_without_a_traceback(name, load_benchmark, tmp_path, monkeypatch):
    module = load_benchmark(name)

    def stopped(*args, **kwargs):
        raise Stopped

    monkeypatch.setattr(module, "run_all", stopped)
    argv = ["--quick", "--out", str(tmp_path / "out")] if name == "scaling_study" else [
        "--cases", "1", "--seeds", "1", "--episodes", "3", "--window", "2", "--out", str(tmp_path / "out")]
    assert module.main(argv) == 130


def test_best_trailing_mean_is_the_highest_point_of_the_trailing_mean(tmp_path):
    rows = write_log(tmp_path / "e.csv", {"robot_0": [0.0, 6.0, 2.0, 2.0], "robot_1": [2.0, 6.0, 2.0, 0.0]})
    # per-episode means 1, 6, 2, 1; trailing mean of 2: 1, 3.5, 4, 1.5
    assert analysis.best_trailing_mean(rows, window=2) == pytest.approx(4.0)
