"""Smoke tests of benchmarks/generalisation.py on tiny maps (its learning is measured in docs/shared_policy.md)."""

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
