"""Smoke tests of benchmarks/env_throughput.py: its own-env loop, the do-nothing floor, the goal checks.

The peers (POGEMA, rware) are not run here: they need their own virtual
environments and the network.
"""

import pytest
from pettingzoo.test import api_test

import warehouse_env
from warehouse_env import paper_case


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("env_throughput")


@pytest.mark.parametrize("column", ["env", "raw_env", "parallel", "floor", "core-floor"])
def test_measurement_gives_a_positive_rate(bench, column):
    result = bench.measure(column, paper_case(5), seconds=0.1, warmup=0.02)
    assert result["agent_steps"] > 0
    assert result["cpu_seconds"] >= 0.1
    assert result["rate"] == pytest.approx(result["agent_steps"] / result["cpu_seconds"])
    assert result["wall_rate"] == pytest.approx(result["agent_steps"] / result["wall_seconds"])


@pytest.mark.parametrize("floor", ["DoNothingAEC", "CoreFloorAEC"])
def test_floors_pass_the_pettingzoo_api_test(bench, floor):
    api_test(getattr(bench, floor)(paper_case(5, max_cycles=3)), num_cycles=10)


def test_core_floor_moves_robots_through_the_core(bench):
    env = bench.CoreFloorAEC(paper_case(1))
    env.reset()
    before = env.observe("robot_0")
    env.step(0)
    after = env.observe("robot_0")
    assert before[0, 0] == 1 and after[0, 1] == 1 and after[0, 0] == 0


def test_aec_loop_counts_only_non_none_actions_and_resets(bench):
    steps = []

    class Recording(bench.DoNothingAEC):
        def step(self, action):
            steps.append(action)
            super().step(action)

    env = Recording(paper_case(5, max_cycles=2))
    driver = bench.aec_steps(env, list(range(4)) * 4, seed=0, chunk=1)
    counted = sum(next(driver) for _ in range(24))
    # 24 actions are three episodes of 2 cycles x 4 robots; the first two ended
    # with 4 None steps each, the third is ended but not yet stepped out.
    assert counted == 24
    assert sum(a is not None for a in steps) == 24
    assert steps.count(None) == 8


def test_goal_verdicts_follow_the_rates(bench):
    def cells(**rates):
        return {column: {"median": rate} for column, rate in rates.items()}

    table = {
        "10x10x4": cells(env=900.0, raw_env=70.0, floor=100.0, **{"pogema-pettingzoo": 100.0, "core-floor": 80.0},
                         rware=70.0),
        "64x64x64": cells(env=100.0, raw_env=60.0, floor=100.0, **{"core-floor": 100.0}),
    }
    verdicts = {g["goal"]: g["verdict"] for g in bench.goals(table)}
    assert verdicts == {
        "env() / pogema-pettingzoo at 10x10x4": "PASS",
        "env() / rware at 10x10x4": "FAIL",
        "raw_env / floor at 10x10x4": "PASS",
        "raw_env / core-floor at 10x10x4": "PASS",
        "raw_env / floor at 64x64x64": "FAIL",
        "raw_env / core-floor at 64x64x64": "FAIL",
        "env() cost per agent-step 64x64x64 / 10x10x4": "FAIL",
    }


# benchmarks/batch_throughput.py: its loop without the peer venvs, the peer table and the goal.
@pytest.fixture(scope="module")
def batch_bench(load_benchmark):
    return load_benchmark("batch_throughput")


def test_batch_throughput_runs_without_the_peers(batch_bench, monkeypatch, capsys):
    def no_venv(name):
        raise AssertionError(f"--skip-peers set up the {name} venv")

    monkeypatch.setattr(batch_bench, "peer_python", no_venv)
    monkeypatch.setattr(batch_bench, "start_up", lambda: None)
    monkeypatch.setattr(batch_bench, "BATCHES", (2,))
    monkeypatch.setattr(batch_bench, "SIZES", {"10x10x4": batch_bench.SIZES["10x10x4"]})
    batch_bench.main(["--seconds", "0.02", "--skip-peers"])
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines if line.split()[:2] == ["10x10x4", "2"]]
    assert len(rows) == 2  # the main table's row and the peer table's
    assert rows[1][3:8] == ["-"] * 5  # no POGEMA, no jumanji
    assert lines[-1] == "goal: vector / POGEMA native at K = 1024 on 10x10x4 >= 250x: not measured"


@pytest.mark.parametrize("mode", ["paper", "local"])
def test_batch_throughput_mode_sets_the_vector_observation(batch_bench, monkeypatch, capsys, mode):
    monkeypatch.setattr(batch_bench, "start_up", lambda: None)
    monkeypatch.setattr(batch_bench, "BATCHES", (2,))
    monkeypatch.setattr(batch_bench, "SIZES", {"10x10x4": batch_bench.SIZES["10x10x4"]})
    batch_bench.main(["--seconds", "0.02", "--skip-peers", "--mode", mode])
    row = next(line.split() for line in capsys.readouterr().out.splitlines() if line.split()[:2] == ["10x10x4", "2"])
    obs = warehouse_env.vector_env(batch_bench.SIZES["10x10x4"](), num_envs=1, observation=mode).reset()[0]
    assert int(row[3].replace(",", "")) == obs.nbytes // 4  # obs B/step: one robot's observation in that mode


def test_batch_throughput_copy_cost_measures_both_settings_side_by_side(batch_bench, monkeypatch, capsys):
    def full_run():
        raise AssertionError("--copy-cost ran the full benchmark")

    monkeypatch.setattr(batch_bench, "start_up", full_run)
    monkeypatch.setattr(batch_bench, "COPY_COST", ("10x10x4", 2, ("paper", "channels")))
    batch_bench.main(["--copy-cost", "--seconds", "0.02", "--rounds", "1"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("copy cost: vector_env(...).step at K = 2 on 10x10x4")
    rows = [line.split() for line in lines[2:]]
    assert [row[0] for row in rows] == ["paper", "channels"]
    for row in rows:
        without, with_copy = (float(cell.replace(",", "")) for cell in row[1:3])
        assert row[3].endswith("x") and float(row[3][:-1]) == pytest.approx(with_copy / without, abs=0.006)
    kilobytes = {row[0]: int(row[4].replace(",", "")) for row in rows}
    assert kilobytes["channels"] > kilobytes["paper"] > 0  # four float32 planes against one int8 grid


def test_batch_throughput_tasks_cost_compares_lifelong_with_one_shot(batch_bench, monkeypatch, capsys):
    monkeypatch.setattr(batch_bench, "TASKS_COST", ("10x10x4", 2, "channels", 0.8))
    batch_bench.main(["--tasks-cost", "--seconds", "0.02", "--rounds", "1"])
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[2:-1]]
    assert [row[:2] for row in rows] == [["one-shot", "False"], ["one-shot", "True"], ["lifelong", "False"],
                                         ["lifelong", "True"]]
    rates = {(row[0], row[1]): float(row[2].replace(",", "")) for row in rows}
    ratio = min(rates["lifelong", w] / rates["one-shot", w] for w in ("False", "True"))
    assert lines[-1].startswith("goal: lifelong / one-shot >= 0.8: ") and lines[-1].endswith(f"({ratio:.2f}x)")


@pytest.mark.parametrize("tasks", ["one-shot", "lifelong"])
def test_the_bare_kernel_resets_the_episodes_that_end(tasks):
    """The benchmarks' core rows (``compiled.bare``: no final infos) keep stepping live warehouses past
    ``max_cycles``: the kernel's auto-reset does not depend on the final infos being written."""
    import dataclasses

    import numpy as np

    from warehouse_env import batch
    from warehouse_env.batch import compiled, kernels

    config = dataclasses.replace(paper_case(5), max_cycles=3, tasks=tasks, observation="channels")
    params = compiled.params_of(config)
    state = batch.new_state(batch.rules_of(config), 2)
    everyone = np.arange(2)
    kernels.reset(everyone, state, False)
    outputs, finals = compiled.bare(state, params)
    actions = np.random.default_rng(0).integers(0, 4, (10, 2, config.n_robots)).astype(np.intp)
    for cycle_actions in actions:
        assert kernels.step(everyone, 1, True, cycle_actions, state, params, outputs, finals) == 0
        assert (state.cycle < 3).all() and state.acting.any(axis=1).all()


def test_batch_throughput_ratios_and_goal_follow_the_rates(batch_bench):
    jumanji = {"rate": 1e5, "compile_seconds": 9.5}
    rows = [{"size": "10x10x4", "num_envs": 1024, "vector": 2e7, "obs_bytes": 100, "fill": 8.0,
             "pogema": 1e5, "jumanji": jumanji},
            {"size": "10x10x4", "num_envs": 8192, "vector": 3e7, "obs_bytes": 100, "fill": 6.0,
             "pogema": 1e5, "jumanji": None}]
    header, first, second = (line.split() for line in batch_bench.peer_table(rows))
    assert first == ["10x10x4", "1024", "20,000,000", "100,000", "200.0x", "100,000", "200.0x", "9.5", "2.00",
                     "8.00", "25%"]
    assert second[5:8] == ["-"] * 3 and second[4] == "300.0x"
    assert batch_bench.goal_line(rows).endswith("FAIL (200.0x)")
    rows[0]["vector"] = 2.5e7
    assert batch_bench.goal_line(rows).endswith("PASS (250.0x)")


def test_batch_throughput_rejects_bad_settings(batch_bench):
    with pytest.raises(SystemExit):
        batch_bench.main(["--peer-max-k", "0", "--skip-peers"])


# benchmarks/resume_cost.py: the replay it times is the loaded learner's replay of the training resets.
def test_resume_cost_times_the_replay_of_every_training_reset(load_benchmark, monkeypatch):
    from warehouse_rl.algorithms.independent import IndependentLearner

    bench, replays, resets = load_benchmark("resume_cost"), [], []
    replay = IndependentLearner._replay_resets

    def counted(learner):
        reset = learner.env.reset
        learner.env.reset = lambda **kwargs: resets.append(kwargs) or reset(**kwargs)
        replays.append(learner.episodes_done)
        replay(learner)

    monkeypatch.setattr(IndependentLearner, "_replay_resets", counted)
    result = bench.measure("q", 4)
    assert replays == [4] and resets == [{"seed": 0}, {}, {}, {}]
    assert result["train"] > 0 and result["ratio"] == result["replay"] / result["train"]


# benchmarks/lifelong_throughput.py: --quick prints its table and each line's peak, and draws the figure.
def test_lifelong_throughput_quick_run(load_benchmark, tmp_path, capsys):
    figure = tmp_path / "throughput.png"
    load_benchmark("lifelong_throughput").main(["--quick", "--out", str(figure)])
    lines = capsys.readouterr().out.splitlines()
    rows = [line.strip("| ").split(" | ") for line in lines if line.startswith("| 16x16 |")]
    assert [row[2] for row in rows] == ["4", "8"]
    assert all(float(row[3]) >= float(row[5]) and row[8] == "0" for row in rows)  # never below greedy, never blocked
    assert any(line.startswith("peak 16x16 density 0.1:") for line in lines)
    assert figure.stat().st_size > 0
