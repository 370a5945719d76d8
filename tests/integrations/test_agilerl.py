"""AgileRL: its vector env (``AsyncPettingZooVecEnv``) and IPPO with one network for all robots
(run by ``.ci/integration agilerl``)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("agilerl")
torch = pytest.importorskip("torch")

from agilerl.algorithms import IPPO as AgileRLIPPO  # noqa: E402
from agilerl.vector.pz_async_vec_env import AsyncPettingZooVecEnv  # noqa: E402

import warehouse_env  # noqa: E402
from warehouse_env import WarehouseConfig  # noqa: E402
from warehouse_env.integrations.agilerl import IPPO  # noqa: E402

SMALL = WarehouseConfig.from_ascii("A . a\n. . .\nB . b", max_cycles=6, flatten=True)
"""Two robots two moves from their delivery points: random play delivers or runs out of time."""


def vec_env(config: WarehouseConfig, num_envs: int = 3, **fields) -> AsyncPettingZooVecEnv:
    return AsyncPettingZooVecEnv([lambda: warehouse_env.parallel_env(config, **fields)] * num_envs)


@pytest.fixture
def close():
    """``close(env)``: the vector env, closed (its worker processes ended) after the test."""
    envs = []
    yield lambda env: envs.append(env) or env
    for env in envs:
        env.close()


def ippo(env, cls=IPPO, **kwargs):
    torch.manual_seed(0)
    return cls(observation_spaces=[env.single_observation_space(a) for a in env.agents],
               action_spaces=[env.single_action_space(a) for a in env.agents],
               agent_ids=list(env.agents), **kwargs)


def test_the_recipe_in_the_docs_runs(run_recipes):
    (namespace,) = run_recipes("agilerl")
    assert set(namespace["reward"]) == {"robot_0", "robot_1", "robot_2", "robot_3"}


def test_episodes_end_exactly_when_every_robot_is_done_or_at_max_cycles(close):
    env = close(vec_env(SMALL, fixed_agents=True))
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    length = np.zeros(env.num_envs, dtype=int)
    delivered = np.zeros((env.num_envs, 2), dtype=bool)  # the +10 of the delivering move seen this episode
    ends = {"delivered": 0, "truncated": 0}
    for _ in range(200):
        obs, reward, terminated, truncated, _ = env.step({a: rng.integers(4, size=env.num_envs) for a in env.agents})
        assert not any(np.isnan(o).any() for o in obs.values()), "no NaN observation reaches the policy"
        length += 1
        rewards = np.stack([reward["robot_0"], reward["robot_1"]], axis=1)
        delivered |= rewards > 5
        done = np.stack([terminated[a] | truncated[a] for a in ("robot_0", "robot_1")], axis=1)
        for k in range(env.num_envs):
            assert done[k, 0] == done[k, 1], "both robots of a copy end together"
            if not done[k, 0]:
                continue
            if delivered[k].all():
                ends["delivered"] += 1
                assert (rewards[k] > 5).any(), "no extra step: it ends with the last delivery"
                assert length[k] <= SMALL.max_cycles
            else:
                ends["truncated"] += 1
                assert length[k] == SMALL.max_cycles, "no early reset: only time ends an undelivered episode"
            assert [bool(terminated[a][k]) for a in ("robot_0", "robot_1")] == list(delivered[k])
            length[k] = 0
            delivered[k] = False
    assert ends["delivered"] > 5 and ends["truncated"] > 5


def test_without_fixed_agents_departed_robots_observe_nan(close):
    """Why the recipe needs ``fixed_agents=True``: AgileRL's vector env fills the observations of
    robots that have left with NaN, which IPPO turns into NaN probabilities."""
    env = close(vec_env(SMALL, num_envs=1))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    seen = False
    for _ in range(100):
        obs, *_ = env.step({a: rng.integers(4, size=1) for a in env.agents})
        seen |= any(np.isnan(o).all() for o in obs.values())
    assert seen


def test_agilerl_refuses_the_default_grid_and_takes_flatten(close):
    env = close(vec_env(warehouse_env.paper_case(3), num_envs=1, fixed_agents=True))
    with pytest.raises(ValueError, match="Unknown observation space type"):
        ippo(env, AgileRLIPPO)
    ippo(close(vec_env(warehouse_env.paper_case(3), num_envs=1, fixed_agents=True, flatten=True)))


def learn_on_a_rollout(agent, env, steps: int = 32):
    """One rollout of ``steps`` vector steps, then ``agent.learn``: AgileRL's loop."""
    obs, info = env.reset(seed=0)
    names = ("states", "actions", "log_probs", "rewards", "dones", "values")
    rollout = {name: {a: [] for a in env.agents} for name in names}
    done = {a: np.zeros(env.num_envs) for a in env.agents}
    for _ in range(steps):
        action, log_prob, _, value = agent.get_action(obs=obs, infos=info)
        next_obs, reward, terminated, truncated, info = env.step(action)
        for a in env.agents:
            for name, part in zip(names, (obs, action, log_prob, reward, done, value)):
                rollout[name][a].append(part[a])
        done = {a: np.logical_or(terminated[a], truncated[a]).astype(float) for a in env.agents}
        obs = next_obs
    agent.learn((*rollout.values(), obs, done))


def test_ippo_trains_each_observation_with_its_own_log_prob(close):
    """With one minibatch and one epoch, the first PPO ratio is exactly 1 when each observation and
    action meet the log-probability they were sampled with, so the policy loss (the mean normalised
    advantage) is 0. AgileRL's own IPPO pairs them with other robots' and steps' log-probabilities."""
    env = close(vec_env(warehouse_env.paper_case(3, max_cycles=20), num_envs=2, fixed_agents=True, flatten=True))
    settings = {"batch_size": 10_000, "update_epochs": 1}
    losses = {}
    for cls in (AgileRLIPPO, IPPO):
        agent = ippo(env, cls, **settings)
        learn_on_a_rollout(agent, env)
        losses[cls] = abs(agent.metrics.get_mean("policy_loss", "robot"))
    assert losses[IPPO] < 1e-8
    assert losses[AgileRLIPPO] > 1e-7, "AgileRL's IPPO pairs them itself now: the learn fix can go"
    assert type(agent.clone()) is IPPO, "AgileRL's clones (population, mutations) keep the fix"


def test_the_action_mask_reaches_ippo_and_it_honours_it(close):
    """The report's case 5 (robots in corners, shelves): with ``action_mask=True`` no masked move
    is ever picked. AgileRL's own IPPO fails on the masks that its vector env batches."""
    config = warehouse_env.paper_case(5, max_cycles=30)
    env = close(vec_env(config, num_envs=2, fixed_agents=True, flatten=True, action_mask=True))
    obs, info = env.reset(seed=0)
    with pytest.raises(ValueError, match="truth value of an array"):
        ippo(env, AgileRLIPPO).get_action(obs=obs, infos=info)
    agent = ippo(env)
    masked_somewhere = False
    for _ in range(120):
        action, *_ = agent.get_action(obs=obs, infos=info)
        for a in env.agents:
            mask = info[a]["action_mask"]
            masked_somewhere |= not mask.all()
            assert mask[np.arange(env.num_envs), action[a]].all(), f"{a} picked a masked move"
        obs, _, _, _, info = env.step(action)
    assert masked_somewhere
