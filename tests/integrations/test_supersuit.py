"""SuperSuit + Stable-Baselines3, PettingZoo's own SB3 tutorial chain (run by ``.ci/integration supersuit``)."""

from __future__ import annotations

import numpy as np
import pytest

supersuit = pytest.importorskip("supersuit")
sb3 = pytest.importorskip("stable_baselines3")

import warehouse_env  # noqa: E402
from warehouse_env import WarehouseConfig  # noqa: E402
from warehouse_env.integrations.supersuit import sb3_vec_env  # noqa: E402

SMALL = WarehouseConfig.from_ascii("A . a\n. . .\nB . b", max_cycles=6)
"""Two robots two moves from their delivery points: random play delivers or runs out of time."""


def test_the_tutorial_chain_in_the_docs_trains_on_the_env_with_fixed_agents(run_recipes):
    (namespace,) = run_recipes("supersuit")
    # SB3 reads info["episode"] as its Monitor record: the env must not put its own there
    assert namespace["model"].ep_info_buffer
    assert all({"r", "l"} <= set(record) for record in namespace["model"].ep_info_buffer)


def test_without_fixed_agents_the_adapter_says_what_to_do():
    with pytest.raises(ValueError, match="fixed_agents=True"):
        sb3_vec_env(warehouse_env.parallel_env(SMALL), 1)


def test_episodes_end_exactly_when_every_robot_is_done_or_time_runs_out():
    venv = sb3_vec_env(warehouse_env.parallel_env(SMALL, fixed_agents=True), 3, seed=0)
    venv.reset()
    rng = np.random.default_rng(0)
    length = np.zeros(3, dtype=int)
    delivered = np.zeros(venv.num_envs, dtype=bool)  # the +10 of the delivering move seen this episode
    ends = {"delivered": 0, "truncated": 0}
    for _ in range(300):
        _, rewards, dones, infos = venv.step(rng.integers(4, size=venv.num_envs))
        length += 1
        delivered |= rewards > 5
        for copy in range(3):
            slots = slice(2 * copy, 2 * copy + 2)
            assert dones[slots][0] == dones[slots][1], "both robots of a copy end together"
            if not dones[slots][0]:
                continue
            if delivered[slots].all():
                ends["delivered"] += 1
                assert (rewards[slots] > 5).any(), "no extra step: it ends with the last delivery"
                assert length[copy] <= 6 and not any("TimeLimit.truncated" in info for info in infos[slots])
            else:
                ends["truncated"] += 1
                assert length[copy] == 6, "no early reset: only time ends an undelivered episode"
                assert all(info.get("TimeLimit.truncated")
                           for info, done in zip(infos[slots], delivered[slots]) if not done)
            length[copy] = 0
            delivered[slots] = False
    assert ends["delivered"] > 5 and ends["truncated"] > 5


def test_a_seed_makes_training_reproducible_and_copies_draw_their_own_maps():
    def train(seed):
        env = warehouse_env.parallel_env(SMALL, fixed_agents=True)
        model = sb3.PPO("MlpPolicy", sb3_vec_env(env, 2), n_steps=32, batch_size=32, seed=seed, verbose=0)
        return model.learn(64).policy.state_dict()

    first, again = train(3), train(3)
    assert all(np.array_equal(first[k].numpy(), again[k].numpy()) for k in first)
    random = warehouse_env.parallel_env(warehouse_env.paper_case(5), random_maps=0.3, fixed_agents=True)
    observations = sb3_vec_env(random, 2, seed=1).reset()
    assert not np.array_equal(observations[0], observations[4]), "copy 0 and copy 1 start on other maps"
