"""Shared-policy training on the batch simulator repeats its recorded logs and parameters, on any x86-64 CPU.

Each entry of :data:`RECORDED` trains a shared learner for a few hundred
steps; ``tests/fixtures/shared_policy_logs.json`` holds its ``episodes.csv``,
its step count and a digest of its policy's parameters. They are recorded and
checked in the portable determinism mode (a fresh process with
``WAREHOUSE_RL_DETERMINISM=portable``), whose bits do not depend on the CPU.
Record them again (only after a change meant to alter results) with
``python tests/test_shared_fixtures.py``.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import pytest

FIXTURE = Path(__file__).parent / "fixtures" / "shared_policy_logs.json"
RANDOM_MAPS = {"rows": 7, "cols": 8, "n_robots": 3, "density": 0.15, "seed": 3, "random_maps": 0.15,
               "max_cycles": 40}
"""``WarehouseConfig.random`` arguments of the random-map runs."""
RECORDED = {
    "ppo-random-maps-masked": ("SharedPPOLearner", RANDOM_MAPS, dict(
        n_envs=2, n_steps=32, batch_size=64, n_epochs=2, features_dim=16, hidden=16, train_max_cycles=12,
        distances="shelves+robots", mask_blocked=True), 3 * 2 * 3 * 32),
    "ppo-case5-shelves": ("SharedPPOLearner", 5, dict(
        n_envs=2, n_steps=32, batch_size=64, n_epochs=2, features_dim=16, hidden=16, train_max_cycles=20,
        distances="shelves", shaping=0.0), 2 * 2 * 4 * 32),
    "ppo-case2-plain": ("SharedPPOLearner", 2, dict(
        n_envs=3, n_steps=16, batch_size=32, n_epochs=2, features_dim=16, hidden=16, train_max_cycles=20),
        3 * 3 * 2 * 16),
    "dqn-random-maps": ("SharedDQNLearner", RANDOM_MAPS, dict(
        n_envs=2, learning_starts=50, batch_size=32, train_max_cycles=10, features_dim=16, hidden=16,
        distances="shelves+robots"), 400),
}
"""Fixture name -> (learner class, the report's case or random-map arguments, config fields, timesteps)."""


def train(name: str) -> dict:
    """Train ``RECORDED[name]`` with seed 1: its log, step count and parameter digest, and the mode it ran in."""
    import warehouse_env
    import warehouse_rl.shared as shared
    from warehouse_env.config import WarehouseConfig
    from warehouse_rl import determinism

    learner_name, env, fields, timesteps = RECORDED[name]
    cls = getattr(shared, learner_name)
    env = WarehouseConfig.random(**env) if isinstance(env, dict) else warehouse_env.paper_case(env)
    learner = cls(env, cls.Config(**fields), seed=1)
    with tempfile.TemporaryDirectory() as folder:
        learner.learn(timesteps=timesteps, log=Path(folder) / "episodes.csv", progress=False)
        log = (Path(folder) / "episodes.csv").read_text()
    digest = hashlib.sha256()
    for value in learner.model.policy.state_dict().values():
        digest.update(value.numpy().tobytes())
    return {"episodes_csv": log, "timesteps_done": learner.timesteps_done,
            "parameters_sha256": digest.hexdigest(), "mode": determinism.current()}


@pytest.mark.parametrize("name", list(RECORDED))
def test_training_on_the_batch_simulator_repeats_the_recorded_logs_and_parameters_bit_for_bit(name, portable_call):
    pytest.importorskip("sb3_contrib")
    run = portable_call("test_shared_fixtures", "train", name)
    assert run.pop("mode") == "portable"
    assert run == json.loads(FIXTURE.read_text())[name]


def record() -> None:
    """Write the fixture from the code as it is now, in the portable mode."""
    from warehouse_rl import determinism

    determinism.use("portable")
    runs = {}
    for name in RECORDED:
        runs[name] = train(name)
        del runs[name]["mode"]
    FIXTURE.write_text(json.dumps(runs, indent=1) + "\n")
    print(f"wrote {FIXTURE}")


if __name__ == "__main__":
    sys.exit(record())
