"""Smoke tests of benchmarks/generalisation.py on tiny maps (its learning is measured in docs/shared_policy.md)."""

import re

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

import warehouse_env  # noqa: E402
from warehouse_env.config import WarehouseConfig  # noqa: E402
from warehouse_rl.shared import SharedPPOConfig, SharedPPOLearner  # noqa: E402


@pytest.fixture(scope="module")
def bench(load_benchmark):
    return load_benchmark("generalisation")


def test_failures_name_every_undelivered_robot_and_its_distance(bench):
    maps = [WarehouseConfig.random(6, 6, 2, 0.1, seed=j, max_cycles=1, observation="channels") for j in range(3)]
    learner = SharedPPOLearner(maps[0], SharedPPOConfig(n_envs=1, features_dim=8, hidden=8, mask_blocked=True), seed=0)
    rows = [row for config in maps for row in bench.evaluate_policy(learner, warehouse_env.env(config), 1, seed=0)]
    lines = bench.explain_failures(learner, maps)
    assert bench.score(learner, maps)["success"] < 1.0
    assert len(lines) == sum(not row["delivered"] for row in rows) > 0
    assert all(line.startswith(("map 0, ", "map 1, ", "map 2, ")) and "around the shelves" in line for line in lines)


def test_load_refuses_training_options(bench, capsys):
    with pytest.raises(SystemExit):
        bench.main(["--load", "policy.zip", "--distances", "shelves"])
    assert "a --load-ed policy keeps" in capsys.readouterr().err


def test_the_embedded_preset_keeps_case_5_and_fills_the_rest_with_shelves(bench):
    config = bench.embedded_preset(12, 11, max_cycles=50)
    assert (config.rows, config.cols, config.max_cycles) == (12, 11, 50)
    assert config.obstacle_mask()[10:, :].all() and config.obstacle_mask()[:, 10:].all()
    with pytest.raises(ValueError, match="does not fit"):
        bench.embedded_preset(8, 10, max_cycles=50)


TINY = ["--robots", "2", "--max-cycles", "20", "--timesteps", "256", "--maps", "2", "--n-envs", "2",
        "--n-steps", "32", "--batch-size", "64", "--n-epochs", "1", "--no-baseline"]


def test_profile_splits_the_training_time_and_the_reference_is_timed_by_its_own_benchmark(bench, tmp_path, capsys):
    checkout = tmp_path / "earlier"
    (checkout / "benchmarks").mkdir(parents=True)
    for package in ("trainers/warehouse_rl", "warehouse_env"):
        (checkout / package).mkdir(parents=True)
        (checkout / package / "__init__.py").write_text("")
    (checkout / "benchmarks" / "generalisation.py").write_text(
        "import os, sys, warehouse_rl\n"
        f"assert os.path.realpath(warehouse_rl.__path__[0]) == {str(checkout / 'trainers' / 'warehouse_rl')!r}\n"
        "assert sys.argv[sys.argv.index('--timesteps') + 1] == '256'\n"
        "print('shared PPO policy (...): trained 256 robot steps, 3 episodes, 4000 s')\n")
    bench.main([*TINY, "--profile", "--reference", str(checkout)])
    out = capsys.readouterr().out
    assert "(n_envs=2, n_steps=32, batch_size=64, n_epochs=1)" in out
    here, ratio = re.search(rf"training time: ([\d.]+) s here, 4000 s for the version in {checkout}: ([\d.]+)x faster",
                            out).groups()
    assert 4000 / (float(here) + 0.05) <= float(ratio) <= 4000 / (float(here) - 0.05)  # here is rounded to 0.1 s
    assert re.search(rf"CPU time: [\d.]+ s here \(training\), [\d.]+ s for the version in {checkout} \(its whole run\)",
                     out)
    parts = [line.split(" | ")[0].lstrip("| ") for line in out.split("went:\n")[1].split("\n\n")[0].splitlines()[2:]]
    assert parts[:4] == ["simulator", "features, masks, potentials", "policy forward (rollouts)", "PPO update"]
    assert "| held-out random | trained | greedy | 2 |" in out


def test_a_loaded_policy_is_scored_again(bench, tmp_path, capsys):
    bench.main([*TINY, "--save", str(tmp_path / "policy.zip")])
    trained = capsys.readouterr().out
    bench.main(["--robots", "2", "--max-cycles", "20", "--maps", "2", "--no-baseline", "--load",
                str(tmp_path / "policy.zip")])
    loaded = capsys.readouterr().out
    assert f"loaded from {tmp_path / 'policy.zip'}" in loaded
    assert trained.split("\n\n", 1)[1] == loaded.split("\n\n", 1)[1], "the same table from the saved policy"


def test_a_reference_that_is_not_a_checkout_is_refused(bench, tmp_path):
    with pytest.raises(SystemExit, match="not a checkout of this project"):
        bench.main([*TINY, "--reference", str(tmp_path)])
    with pytest.raises(SystemExit):
        bench.main(["--load", "policy.zip", "--profile"])


def test_a_reference_whose_benchmark_fails_is_one_line(bench, tmp_path):
    checkout = tmp_path / "broken"
    for folder in ("benchmarks", "trainers", "warehouse_env"):
        (checkout / folder).mkdir(parents=True)
    (checkout / "benchmarks" / "generalisation.py").write_text(
        "print('starting')\nraise SystemExit('generalisation: error: --n-envs is not an option here')\n")
    with pytest.raises(SystemExit) as failed:
        bench.main([*TINY, "--reference", str(checkout)])
    message = str(failed.value)
    assert "\n" not in message
    assert "exit 1" in message and message.count("--n-envs is not an option here") == 1
    assert f"run {checkout / 'benchmarks' / 'generalisation.py'} --rows" in message
