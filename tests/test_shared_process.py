"""A shared-policy learner leaves the process's torch thread count and global generators as it found them."""

from __future__ import annotations

import random

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402

from warehouse_env.config import WarehouseConfig  # noqa: E402
from warehouse_rl.shared import SharedDQNConfig, SharedDQNLearner, SharedPPOConfig, SharedPPOLearner  # noqa: E402
from warehouse_rl.shared.process import ProcessState  # noqa: E402

TINY = SharedPPOConfig(n_envs=2, n_steps=16, batch_size=32, n_epochs=1, features_dim=8, hidden=8,
                       train_max_cycles=10)
MAP = WarehouseConfig.random(5, 5, 2, 0.1, seed=0, random_maps=0.1, max_cycles=10, observation="channels")


def _process() -> tuple:
    return torch.get_num_threads(), torch.get_rng_state(), np.random.get_state(), random.getstate()


def _assert_same(before: tuple, after: tuple) -> None:
    assert after[0] == before[0], "torch's thread count is the caller's again"
    assert torch.equal(after[1], before[1]), "torch's global generator is where the caller left it"
    assert after[2][0] == before[2][0] and np.array_equal(after[2][1], before[2][1]) and after[2][2:] == before[2][2:]
    assert after[3] == before[3], "Python's random is where the caller left it"


@pytest.fixture
def two_threads():
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(threads)


def test_every_call_gives_back_the_thread_count_and_the_generators(two_threads, tmp_path):
    torch.manual_seed(123)
    np.random.seed(5)
    random.seed(7)
    before = _process()
    inside = []
    learner = SharedPPOLearner(MAP, TINY, seed=0)
    _assert_same(before, _process())
    learner.learn(timesteps=64, progress=False, callback=lambda _: inside.append(torch.get_num_threads()) and False)
    assert inside and set(inside) == {1}, "training runs with one torch thread"
    _assert_same(before, _process())
    observation = np.zeros((4, 5, 5), dtype=np.float32)
    observation[1, 0, 0] = observation[3, 4, 4] = 1
    learner.seed_sampling(3)
    learner.act("robot_0", observation, deterministic=False)
    learner.evaluate(episodes=1, seed=0)
    learner.save(tmp_path / "policy.zip")
    SharedPPOLearner.load(tmp_path / "policy.zip")
    SharedDQNLearner(MAP, SharedDQNConfig(n_envs=1, learning_starts=8, batch_size=8, features_dim=8, hidden=8),
                     seed=0).learn(timesteps=16, progress=False)
    _assert_same(before, _process())


def test_what_the_caller_draws_between_calls_changes_no_trained_parameter_or_sampled_action():
    def train(disturb: bool):
        learner = SharedPPOLearner(MAP, TINY, seed=0)
        if disturb:
            torch.rand(3), np.random.rand(3), random.random()
            SharedPPOLearner(MAP, TINY, seed=9)  # SB3 seeds the globals while it builds a model
        learner.learn(timesteps=64, progress=False)
        if disturb:
            torch.manual_seed(1), np.random.seed(1)
        learner.learn(timesteps=64, progress=False)
        observation = np.zeros((4, 5, 5), dtype=np.float32)
        observation[1, 2, 2] = observation[3, 0, 4] = 1
        actions = []
        for _ in range(20):
            actions.append(learner.act("robot_0", observation, deterministic=False))
            if disturb:
                torch.rand(1)
        return learner.model.policy.state_dict(), actions

    (quiet, quiet_actions), (disturbed, disturbed_actions) = train(False), train(True)
    assert all(torch.equal(quiet[name], disturbed[name]) for name in quiet)
    assert quiet_actions == disturbed_actions and len(set(quiet_actions)) > 1


def test_nested_states_swap_only_at_the_outermost_and_keep_the_learners_stream():
    torch.manual_seed(0)
    state = ProcessState(threads=1)
    with state():
        torch.manual_seed(42)
        with state("torch"):
            first = torch.rand(1)
        second = torch.rand(1)
    caller = torch.rand(1)
    with state("torch"):
        third = torch.rand(1)
        with pytest.raises(RuntimeError, match="swapped only"), state("numpy"):
            pass
    torch.manual_seed(42)
    assert torch.equal(torch.cat([first, second, third]), torch.rand(3)), "the learner's stream goes on across calls"
    torch.manual_seed(0)
    assert torch.equal(caller, torch.rand(1)), "the caller's stream did not move"
