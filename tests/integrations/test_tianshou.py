"""Tianshou's PettingZoo path: its ``PettingZooEnv`` wrapper, a Collector, one policy per robot
(run by ``.ci/integration tianshou``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

tianshou = pytest.importorskip("tianshou")

from tianshou.algorithm import (  # noqa: E402
    DQN,
    MARLRandomDiscreteMaskedOffPolicyAlgorithm,
    MultiAgentOffPolicyAlgorithm,
)
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy  # noqa: E402
from tianshou.algorithm.optim import AdamOptimizerFactory  # noqa: E402
from tianshou.data import Collector, VectorReplayBuffer  # noqa: E402
from tianshou.env import DummyVectorEnv  # noqa: E402
from tianshou.env.pettingzoo_env import PettingZooEnv  # noqa: E402
from tianshou.utils.net.common import Net  # noqa: E402

import warehouse_env  # noqa: E402
from warehouse_env import WarehouseConfig  # noqa: E402

SMALL = WarehouseConfig.from_ascii("A . . . .\n. . B . .\nb . . . a", max_cycles=40)
"""Two robots a few moves from their delivery points: random play delivers one, both, or runs out of time."""
RECIPE = {"fixed_agents": True, "mask_in_observation": True}


class RecordingEnv(PettingZooEnv):
    """Tianshou's wrapper, recording the env's own summary whenever Tianshou declares an episode over."""

    def __init__(self, env):
        self.ends = []
        super().__init__(env)

    def step(self, action):
        result = super().step(action)
        if result[2] or result[3]:
            self.ends.append(self.env.episode_summary())
        return result


def collect_random_episodes(config: WarehouseConfig, episodes: int):
    """``episodes`` episodes of Tianshou's random masked policy, one per robot; the stats and the env."""
    np.random.seed(0)
    env = RecordingEnv(warehouse_env.env(config))
    venv = DummyVectorEnv([lambda: env])
    venv.seed(0)
    random = [MARLRandomDiscreteMaskedOffPolicyAlgorithm(action_space=env.action_space) for _ in env.agents]
    collector = Collector(MultiAgentOffPolicyAlgorithm(algorithms=random, env=env), venv)
    return collector.collect(n_episode=episodes, reset_before_collect=True), env


def test_the_recipe_in_the_docs_runs(run_recipes):
    (namespace,) = run_recipes("tianshou")
    assert namespace["stats"].n_collected_steps >= 100


def test_episodes_end_exactly_when_every_robot_is_done_or_at_max_cycles():
    stats, env = collect_random_episodes(dataclasses.replace(SMALL, **RECIPE), 30)
    ends = env.ends[-30:]
    assert len(ends) == 30
    outcomes = {"delivered": 0, "truncated": 0}
    for length, returns, summary in zip(stats.lens, stats.returns, ends):
        if summary["success"]:
            outcomes["delivered"] += 1
        else:
            assert summary["cycles"] == SMALL.max_cycles, "no early end: only time ends an undelivered episode"
            outcomes["truncated"] += 1
        assert length == summary["cycles"] * SMALL.n_robots, "one Tianshou step per robot per cycle, none extra"
        # Tianshou sums each robot's rewards; they are the env's own returns
        assert returns == pytest.approx([summary["returns"][a] for a in env.agents])
    assert outcomes["delivered"] >= 5 and outcomes["truncated"] >= 5


def test_without_fixed_agents_tianshou_cuts_episodes_short():
    """Why the recipe needs ``fixed_agents=True``: Tianshou's wrapper ends the episode as soon as the
    robot whose turn it is has finished, while the other robot still acts. If this fails, Tianshou has
    fixed its wrapper, and ``fixed_agents`` is no longer needed."""
    _, env = collect_random_episodes(SMALL, 30)
    cut = [s for s in env.ends[-30:] if not s["success"] and s["cycles"] < SMALL.max_cycles]
    assert len(cut) >= 5


def grid_mask(observation: np.ndarray) -> np.ndarray:
    """The moves (right, left, up, down) that walls and shelves leave open, read off a "paper" grid."""
    (row, col), = np.argwhere(observation == 1)
    rows, cols = observation.shape
    cells = [(row, col + 1), (row, col - 1), (row - 1, col), (row + 1, col)]
    return np.array([0 <= r < rows and 0 <= c < cols and observation[r, c] != 3 for r, c in cells])


@pytest.mark.parametrize("eps", [0.0, 1.0], ids=["greedy", "exploring"])
def test_the_action_mask_reaches_tianshou_and_dqn_honours_it(eps):
    """An untrained DQN per robot on the report's case 5 (robots in corners, shelves): Tianshou's
    Batch ``mask`` is the env's mask, and neither the greedy argmax nor the exploration picks a masked move."""
    np.random.seed(0)
    config = warehouse_env.paper_case(5, max_cycles=30, **RECIPE)
    env = PettingZooEnv(warehouse_env.env(config))
    algorithms = []
    for _ in env.agents:
        net = Net(state_shape=env.observation_space["observation"].shape, action_shape=4)
        policy = DiscreteQLearningPolicy(model=net, action_space=env.action_space, eps_inference=eps)
        algorithms.append(DQN(policy=policy, optim=AdamOptimizerFactory()))
    venv = DummyVectorEnv([lambda: env])
    venv.seed(0)
    collector = Collector(MultiAgentOffPolicyAlgorithm(algorithms=algorithms, env=env), venv,
                          VectorReplayBuffer(1_000, 1), exploration_noise=True)
    collector.collect(n_step=480, reset_before_collect=True)
    batch = collector.buffer[: len(collector.buffer)]
    expected = np.array([grid_mask(observation) for observation in batch.obs.obs])
    np.testing.assert_array_equal(batch.obs.mask, expected)
    assert not expected.all(), "some moves are masked (corners, shelves)"
    assert batch.obs.mask[np.arange(len(batch)), batch.act].all(), "no masked move was picked"
