"""Independent DQN with Tianshou: one DQN per robot, the env's action masks honoured.

Run: ``python examples/tianshou_dqn.py`` (needs ``pip install "warehouse-env[tianshou]"``).
The structure of Tianshou's own PettingZoo example (``test/pettingzoo/tic_tac_toe.py``)
with the warehouse in place of tic-tac-toe. Two options make the env fit Tianshou's
``PettingZooEnv`` wrapper: ``fixed_agents=True`` (the wrapper ends the episode as soon
as the robot whose turn is next is done, so every robot must end together) and
``mask_in_observation=True`` (the wrapper reads the mask from a Dict observation).
Trains 4 epochs on the report's case 3 (two robots) with distance shaping, then prints
the mean return per robot of greedy test episodes.
"""

import numpy as np
import torch
from tianshou.algorithm import DQN, MultiAgentOffPolicyAlgorithm
from tianshou.algorithm.modelfree.dqn import DiscreteQLearningPolicy
from tianshou.algorithm.optim import AdamOptimizerFactory
from tianshou.data import Collector, CollectStats, VectorReplayBuffer
from tianshou.env import DummyVectorEnv
from tianshou.env.pettingzoo_env import PettingZooEnv
from tianshou.trainer import OffPolicyTrainerParams
from tianshou.utils.net.common import Net

import warehouse_env

SEED = 0
CONFIG = warehouse_env.paper_case(3, fixed_agents=True, mask_in_observation=True, max_cycles=50, reward_closer=0.5)


def get_env() -> PettingZooEnv:
    return PettingZooEnv(warehouse_env.env(CONFIG))


def get_algorithm(env: PettingZooEnv) -> MultiAgentOffPolicyAlgorithm:
    """One DQN per robot. ``n_step_return_horizon`` = number of robots: robots take turns,
    so the observation n buffer steps later is the same robot's next one."""
    state_shape = env.observation_space["observation"].shape
    algorithms = []
    for _ in env.agents:
        net = Net(state_shape=state_shape, action_shape=env.action_space.n, hidden_sizes=[128, 128])
        policy = DiscreteQLearningPolicy(
            model=net, action_space=env.action_space, eps_training=0.2, eps_inference=0.0
        )
        algorithms.append(
            DQN(
                policy=policy,
                optim=AdamOptimizerFactory(lr=1e-3),
                gamma=0.95,
                n_step_return_horizon=len(env.agents),
                target_update_freq=200,
            )
        )
    return MultiAgentOffPolicyAlgorithm(algorithms=algorithms, env=env)


def main() -> None:
    torch.set_num_threads(1)  # the networks are tiny: more threads only contend for the cores
    np.random.seed(SEED)
    torch.manual_seed(SEED)
    training_envs = DummyVectorEnv([get_env for _ in range(4)])
    test_envs = DummyVectorEnv([get_env for _ in range(4)])
    training_envs.seed(SEED)
    test_envs.seed(SEED + 100)
    algorithm = get_algorithm(get_env())

    training_collector = Collector[CollectStats](
        algorithm, training_envs, VectorReplayBuffer(20_000, len(training_envs)), exploration_noise=True
    )
    test_collector = Collector[CollectStats](algorithm, test_envs, exploration_noise=True)
    training_collector.reset()
    training_collector.collect(n_step=64 * len(training_envs))
    result = algorithm.run_training(
        OffPolicyTrainerParams(
            training_collector=training_collector,
            test_collector=test_collector,
            max_epochs=4,
            epoch_num_steps=2_000,
            collection_step_num_env_steps=40,
            update_step_num_gradient_steps_per_sample=0.25,
            batch_size=64,
            test_step_num_episodes=len(test_envs),
            multi_agent_return_reduction=lambda returns: returns.mean(axis=1),
            show_progress=False,
        )
    )
    stats = test_collector.collect(n_episode=8, reset_before_collect=True)
    print(f"trained on {result.train_step} steps in {result.timing.total_time:.0f} s")
    print(f"mean return per robot over {stats.n_collected_episodes} greedy test episodes: {stats.returns.mean():.2f} "
          "(optimum with this shaping 17.30)")


if __name__ == "__main__":
    main()
