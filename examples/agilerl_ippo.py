"""IPPO with AgileRL: one actor and one critic shared by the robots, AgileRL's vector env and its loop.

Run: ``python examples/agilerl_ippo.py`` (needs ``pip install "warehouse-env[agilerl]"``).
The rollout-and-learn loop of AgileRL's IPPO documentation, on the report's
case 3 (two robots) with the egocentric view and distance shaping. The env
needs ``fixed_agents=True`` (AgileRL's vector env cannot handle robots
leaving) and ``flatten=True`` (AgileRL's default networks take 1-D
observations); ``action_mask=True`` gives IPPO the masks. ``IPPO`` comes from
``warehouse_env.integrations.agilerl``: AgileRL's, with its ``learn`` fixed for
agents that share a network and its masks taken from the vector env. Prints
the mean return per robot of the episodes of each iteration.
"""

import numpy as np
import torch
from agilerl.vector.pz_async_vec_env import AsyncPettingZooVecEnv

import warehouse_env
from warehouse_env.integrations.agilerl import IPPO

NUM_ENVS = 4
ITERATIONS = 10


def make_env():
    return warehouse_env.parallel_env(
        warehouse_env.paper_case(3, observation="local", reward_closer=0.5, max_cycles=50),
        fixed_agents=True, flatten=True, action_mask=True,
    )


def main() -> None:
    torch.set_num_threads(1)  # the networks are tiny: more threads only contend for the cores
    torch.manual_seed(0)
    np.random.seed(0)  # AgileRL shuffles its minibatches with NumPy's global generator
    env = AsyncPettingZooVecEnv([make_env for _ in range(NUM_ENVS)])
    obs, info = env.reset(seed=0)
    agent = IPPO(
        observation_spaces=[env.single_observation_space(a) for a in env.agents],
        action_spaces=[env.single_action_space(a) for a in env.agents],
        agent_ids=list(env.agents),  # robot_0, robot_1, ...: one group "robot", one shared network
        batch_size=256,
        learn_step=1024,
        lr=1e-3,
    )
    scores = np.zeros((NUM_ENVS, len(agent.agent_ids)))
    done = {a: np.zeros(NUM_ENVS) for a in agent.agent_ids}
    for iteration in range(ITERATIONS):
        states, actions, log_probs, rewards, dones, values = ({a: [] for a in agent.agent_ids} for _ in range(6))
        completed = []
        for _ in range(-(agent.learn_step // -NUM_ENVS)):
            action, log_prob, _, value = agent.get_action(obs=obs, infos=info)
            next_obs, reward, termination, truncation, info = env.step(action)
            scores += np.array([reward[a] for a in agent.agent_ids]).T
            for a in agent.agent_ids:
                states[a].append(obs[a])
                actions[a].append(action[a])
                log_probs[a].append(log_prob[a])
                rewards[a].append(reward[a])
                dones[a].append(done[a])
                values[a].append(value[a])
            done = {a: np.logical_or(termination[a], truncation[a]).astype(float) for a in agent.agent_ids}
            for k in np.flatnonzero(np.all([done[a] for a in agent.agent_ids], axis=0)):
                completed.append(scores[k].mean())  # the vector env has reset copy k already
                scores[k] = 0.0
            obs = next_obs
        agent.learn((states, actions, log_probs, rewards, dones, values, next_obs, done))
        print(f"iteration {iteration + 1}: mean return per robot {np.mean(completed):6.2f} "
              f"over {len(completed)} episodes")
    env.close()
    print(f"mean return per robot, last iteration: {np.mean(completed):.2f} (optimum with this shaping 17.30)")


if __name__ == "__main__":
    main()
