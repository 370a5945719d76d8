"""The batched ``predict(observations)`` of every learner: the same actions as one robot at a time, its forms, its
errors, and the evaluation that uses it (turn by turn unchanged; ``parallel=True`` one call per cycle)."""

from __future__ import annotations

import numpy as np
import pytest

import warehouse_env
from warehouse_rl.algorithms.dqn import DQNConfig, DQNLearner
from warehouse_rl.algorithms.tabular_q import QLearner
from warehouse_rl.common import play_episode

INDEPENDENT = {
    "q": lambda env: QLearner(env, seed=0),
    "dqn-stacked": lambda env: DQNLearner(env, DQNConfig(backend="stacked"), seed=0),
    "dqn-torch": lambda env: DQNLearner(env, DQNConfig(backend="torch"), seed=0),
}


def case5(max_cycles: int = 60):
    return warehouse_env.env(warehouse_env.paper_case(5, max_cycles=max_cycles))


def cycle_observations(env, cycles: int = 30) -> list[dict]:
    """The observations of every robot at the start of each of ``cycles`` cycles of random moves."""
    parallel = warehouse_env.parallel_env(env.unwrapped.config)
    observations, _ = parallel.reset(seed=3)
    rng, seen = np.random.default_rng(0), []
    while parallel.agents and len(seen) < cycles:
        seen.append(observations)
        observations = parallel.step({a: int(rng.integers(4)) for a in parallel.agents})[0]
    return seen


@pytest.fixture(scope="module", params=sorted(INDEPENDENT))
def trained(request):
    learner = INDEPENDENT[request.param](case5())
    return learner.learn(4, progress=False)


def test_predict_gives_every_robot_the_action_it_gets_alone(trained):
    for observations in cycle_observations(trained.env):
        stacked = np.stack([observations[a] for a in trained.agents])
        trained._eval_rng = np.random.default_rng(1)  # Q-learning's unseen states draw from it, robot by robot
        alone = [trained.act(a, observations[a]) for a in trained.agents]
        trained._eval_rng = np.random.default_rng(1)
        actions, state = trained.predict(observations)
        trained._eval_rng = np.random.default_rng(1)
        batch, _ = trained.predict(stacked)
        assert state is None
        assert list(actions) == list(observations) and list(actions.values()) == alone
        assert batch.dtype == np.int64 and batch.shape == (len(trained.agents),) and batch.tolist() == alone


def test_stacked_q_values_of_a_batch_are_the_bits_of_one_robot_at_a_time():
    learner = INDEPENDENT["dqn-stacked"](case5()).learn(3, progress=False)
    rng = np.random.default_rng(0)
    for _ in range(50):
        agents = rng.permutation(len(learner.agents))[: rng.integers(1, len(learner.agents) + 1)]
        x = (rng.random((agents.size, learner.n_in)) * 3).astype(np.float32)
        batch = learner.nets.q_values_batch(agents, x)
        for j, i in enumerate(agents):
            assert batch[j].tobytes() == learner.nets.q_values(i, x[j]).tobytes()


def test_a_subset_of_robots_and_an_empty_dict(trained):
    observations = cycle_observations(trained.env, 1)[0]
    some = {a: observations[a] for a in ("robot_3", "robot_1")}
    actions, _ = trained.predict(some)
    assert list(actions) == ["robot_3", "robot_1"] and all(isinstance(a, int) for a in actions.values())
    assert trained.predict({}) == ({}, None)


@pytest.mark.parametrize(("call", "error", "message"), [
    (lambda learner, o: learner.predict({"robot_9": o["robot_0"]}), KeyError, r"unknown agent\(s\) \['robot_9'\]"),
    (lambda learner, o: learner.predict({"robot_0": o["robot_0"][:2]}), ValueError, "robot_0: expected an observation of shape"),
    (lambda learner, o: learner.predict(np.stack([o["robot_0"]] * 3)), ValueError, r"expected observations of shape \(4, "),
    (lambda learner, o: learner.predict(o, deterministic=False), ValueError, "no action distribution to sample"),
    (lambda learner, o: learner.act("robot_9", o["robot_0"]), KeyError, r"unknown agent\(s\) \['robot_9'\]"),
    (lambda learner, o: learner.act("robot_0", o["robot_0"][:2]), ValueError, "robot_0: expected an observation of shape"),
])
def test_bad_batches_fail_in_one_line(trained, call, error, message):
    observations = cycle_observations(trained.env, 1)[0]
    with pytest.raises(error, match=message) as info:
        call(trained, observations)
    assert "\n" not in str(info.value)


def test_evaluate_plays_as_the_per_robot_loop_did(trained):
    trained._eval_rng = np.random.default_rng(trained._eval_seed)

    def greedy(agent, obs, info):
        i = trained._index[agent]
        return trained._greedy(i, obs, trained._eval_rng) + trained._action_start[i]

    before = [row for episode in range(2) for row in
              play_episode(trained.env, greedy, seed=5 if episode == 0 else None).rows(episode)]
    assert trained.evaluate(2, seed=5) == before


@pytest.mark.parametrize("algo", sorted(INDEPENDENT))
def test_parallel_evaluation_is_the_aec_one_with_a_single_robot(algo):
    learner = INDEPENDENT[algo](warehouse_env.env(warehouse_env.paper_case(1))).learn(3, progress=False)
    assert learner.evaluate(2, seed=0, parallel=True) == learner.evaluate(2, seed=0)


def test_parallel_evaluation_calls_predict_once_per_cycle(trained):
    calls = []
    predict = trained.predict
    trained.predict = lambda observations, **kw: (calls.append(list(observations)), predict(observations, **kw))[1]
    try:
        rows = trained.evaluate(1, seed=0, parallel=True)
    finally:
        del trained.predict
    assert len(calls) == max(r["moves"] for r in rows)
    assert calls[0] == trained.agents
    assert sum(len(agents) for agents in calls) == sum(r["moves"] for r in rows)


def test_parallel_evaluation_needs_a_warehouse_env():
    from pettingzoo.utils import BaseWrapper

    class Foreign(BaseWrapper):  # an AEC env that is no warehouse (no WarehouseConfig)
        config = None

        @property
        def unwrapped(self):
            return self

    with pytest.raises(ValueError, match="needs a warehouse env"):
        QLearner(Foreign(case5())).evaluate(1, parallel=True)


@pytest.mark.parametrize("mask_blocked", [False, True])
def test_the_shared_policy_predicts_a_batch_as_it_acts_one_robot_at_a_time(mask_blocked):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("sb3_contrib")
    from warehouse_rl.shared import SharedPPOConfig, SharedPPOLearner

    learner = SharedPPOLearner(case5(), SharedPPOConfig(n_envs=1, mask_blocked=mask_blocked), seed=0)
    for observations in cycle_observations(warehouse_env.env(learner.env_config), 10):
        alone = [learner.act(a, o) for a, o in observations.items()]
        actions, state = learner.predict(observations)
        batch, _ = learner.predict(np.stack(list(observations.values())))
        assert state is None and list(actions.values()) == alone and batch.tolist() == alone
    renamed = {"robot_7": observations["robot_0"]}  # the policy acts for any robot, of any env
    assert learner.predict(renamed)[0] == {"robot_7": alone[0]}
    with pytest.raises(ValueError, match=r"expected observations of shape \(robots, 4, "):
        learner.predict(observations["robot_0"])
    rows = learner.evaluate(1, seed=0, parallel=True)
    assert [r["agent"] for r in rows] == learner.agents
