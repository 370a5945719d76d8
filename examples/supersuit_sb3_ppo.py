"""One shared PPO policy for every robot, through SuperSuit and Stable-Baselines3 (PettingZoo's SB3 tutorial).

Run: ``python examples/supersuit_sb3_ppo.py`` (needs ``pip install "warehouse-env[supersuit]"``).
Trains 24,000 robot-steps on the report's case 3 (two robots) and
prints the mean return per robot of greedy episodes before and after.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

import warehouse_env
from warehouse_env.integrations.supersuit import sb3_vec_env


def make_env():
    """Case 3 with a fixed set of agents (SuperSuit needs one) and the egocentric view (it generalises fast)."""
    return warehouse_env.parallel_env(warehouse_env.paper_case(3), fixed_agents=True, max_cycles=50,
                                      observation="local")


venv = VecMonitor(sb3_vec_env(make_env(), num_envs=8))  # 8 copies x 2 robots = 16 slots of one shared policy
model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, learning_rate=1e-3, ent_coef=0.01, seed=0, verbose=0)


def greedy_return(model, episodes: int = 5) -> float:
    """Mean return per robot of greedy episodes on the parallel env."""
    play = make_env()
    returns = []
    for episode in range(episodes):
        observations, _ = play.reset(seed=episode)
        total = dict.fromkeys(play.possible_agents, 0.0)
        while play.agents:
            actions = {a: int(model.predict(observations[a], deterministic=True)[0]) for a in play.agents}
            observations, rewards, _, _, _ = play.step(actions)
            for agent, reward in rewards.items():
                total[agent] += reward
        returns.append(np.mean(list(total.values())))
    return float(np.mean(returns))


print(f"before training: mean greedy return per robot {greedy_return(model):.2f}")
model.learn(24_000)
training = [record["r"] for record in model.ep_info_buffer]
print(f"training episodes: mean return per robot over the last {len(training)}: {np.mean(training):.2f}")
print(f"after training: mean greedy return per robot {greedy_return(model):.2f} (optimum 8.30)")
