"""SuperSuit + Stable-Baselines3, PettingZoo's own SB3 tutorial chain (run by ``.ci/integration supersuit``)."""

from __future__ import annotations

import numpy as np
import pytest

supersuit = pytest.importorskip("supersuit")
sb3 = pytest.importorskip("stable_baselines3")

from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

import warehouse_env  # noqa: E402
from warehouse_env import WarehouseConfig  # noqa: E402
from warehouse_env.integrations.supersuit import sb3_vec_env  # noqa: E402
from warehouse_env.parallel import WarehouseParallelEnv  # noqa: E402

SMALL = WarehouseConfig.from_ascii("A . a\n. . .\nB . b", max_cycles=6)
"""Two robots two moves from their delivery points: random play delivers or runs out of time."""


def test_the_chains_in_the_docs_train_with_black_death_and_with_fixed_agents(run_recipes):
    black_death, fixed = run_recipes("supersuit")
    for namespace in (black_death, fixed):
        # SB3 reads info["episode"] as its Monitor record: the env must not put its own there
        assert namespace["model"].num_timesteps == 4_096 and namespace["model"].ep_info_buffer
        assert all({"r", "l"} <= set(record) for record in namespace["model"].ep_info_buffer)
    assert not black_death["env"].par_env.unwrapped.config.fixed_agents and fixed["env"].config.fixed_agents
    # 128 steps of 8 copies: every copy ends an episode, at most max_cycles = 100 cycles and the empty step
    assert len(black_death["model"].ep_info_buffer) == 8 * 4
    assert all(record["l"] <= 101 for record in black_death["model"].ep_info_buffer)


class EpisodeEnds(BaseCallback):
    """What SB3 sees per copy: episode ends (every slot of a copy done), their lengths, steps where some
    robots had left and others still moved."""

    def __init__(self, copies: int, robots: int):
        super().__init__()
        self.shape, self.lengths, self.last_rewards, self.staggered = (copies, robots), [], [], 0
        self._length = np.zeros(copies, dtype=int)
        self._delivered = np.zeros(self.shape, dtype=bool)

    def _on_step(self) -> bool:
        dones = self.locals["dones"].reshape(self.shape).astype(bool)
        rewards = self.locals["rewards"].reshape(self.shape)
        assert (dones.all(axis=1) == dones.any(axis=1)).all(), "the robots of a copy end together"
        # black_death: a robot that has left reads zeros (reward and observation) until its copy's episode ends
        observations = self.locals["new_obs"].reshape(*self.shape, -1)
        left = self._delivered & ~dones
        assert (rewards[left] == 0).all() and (observations[left] == 0).all()
        self.staggered += int((left.any(axis=1) & (~left & (rewards != 0)).any(axis=1)).sum())
        self._delivered |= rewards > 5
        self._length += 1
        for copy in np.flatnonzero(dones.all(axis=1)):
            self.lengths.append(int(self._length[copy]))
            self.last_rewards.append(rewards[copy].tolist())
            self._length[copy], self._delivered[copy] = 0, False
        return True


CHAIN_CONFIGS = {
    "defaults": WarehouseConfig(max_cycles=50),  # the report's case 5, 4 robots; time ends every episode
    "staggered": SMALL,  # robots deliver at different cycles, and leave agents one at a time
}


@pytest.mark.parametrize("config", CHAIN_CONFIGS.values(), ids=CHAIN_CONFIGS)
def test_pettingzoos_sb3_tutorial_chain_with_black_death_trains_without_fixed_agents(config, monkeypatch):
    """The chain of PettingZoo's SB3 tutorial, as it writes it, on the default fixed_agents=False."""
    ends, empty_steps = [], []  # what the env itself sees: its episode ends, and the empty steps after them
    step = WarehouseParallelEnv.step

    def spy(env, actions):
        live = bool(env.agents)
        out = step(env, actions)
        ends.extend([env.cycle] if live and not env.agents else [])
        empty_steps.extend([] if live else [out])
        return out

    monkeypatch.setattr(WarehouseParallelEnv, "step", spy)  # the copies are clones: patch their class
    env = warehouse_env.parallel_env(config)
    assert not env.config.fixed_agents
    env = supersuit.black_death_v3(env)
    env.reset(seed=0)
    env = supersuit.pettingzoo_env_to_vec_env_v1(env)
    env = supersuit.concat_vec_envs_v1(env, 8, num_cpus=1, base_class="stable_baselines3")
    model = sb3.PPO("MlpPolicy", env, batch_size=256, n_steps=64, verbose=0)  # seed= fails there (docs)
    robots = config.n_robots
    counter = EpisodeEnds(copies=8, robots=robots)
    model.learn(2 * 64 * 8 * robots, callback=counter)  # 2 rollouts of 64 steps of every slot
    assert model.num_timesteps == 2 * 64 * 8 * robots
    assert len(counter.lengths) >= 16, "each of the 8 copies ends at least two episodes in 128 steps"
    # black_death ends an episode one step after the env does, with a step of no actions: the env returns
    # empty dicts, and every robot's slot reads done with reward 0 then
    assert counter.lengths == [cycles + 1 for cycles in ends[: len(counter.lengths)]]
    assert len(ends) - len(counter.lengths) <= 8, "only the copies' last, unseen steps are left"
    assert all(out == ({}, {}, {}, {}, {}) for out in empty_steps) and len(empty_steps) == len(counter.lengths)
    assert all(rewards == [0.0] * robots for rewards in counter.last_rewards)
    assert max(counter.lengths) == config.max_cycles + 1
    if config is SMALL:
        assert min(counter.lengths) < config.max_cycles + 1, "some episodes end with the last delivery"
        assert counter.staggered > 10, "robots left while others still moved"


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
