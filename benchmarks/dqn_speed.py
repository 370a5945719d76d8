"""Training speed of our independent DQN against Stable-Baselines3's DQN at matched settings.

Both learners train the same network (input 100 -> 24 -> ReLU -> 24 -> ReLU ->
4) with Adam at learning rate 0.001, gamma 0.9, minibatches of 32, one
gradient step per agent step, learning from the 32nd step, a replay memory of
10,000 and a target sync every 50 steps, on one torch thread. SB3 runs on a
single-agent Gymnasium view of the report's case 1 (one robot), driven
through our AEC env, since SB3 has no multi-agent DQN; ours runs on the same
case 1 and, to show what stacking the agents' networks buys, on case 5 (four
robots, four independent networks trained in one batched step). Four
independent SB3 learners could not beat SB3's single-agent rate per agent
step, so that rate is the baseline of both rows. Exploration differs in shape
(SB3's schedule is linear, ours multiplicative); both explore at 0.9 to start
and 0.01 at the end, and the step cost does not depend on it.

Each measurement is repeated ``--repeats`` times, alternating the learners so
that a shared machine's load falls on all of them; the table shows the
median rate.

    python benchmarks/dqn_speed.py [--steps 10000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium
import numpy as np

import warehouse_env
from warehouse_rl.algorithms.dqn import DQNConfig, DQNLearner

SETTINGS = {"batch_size": 32, "learning_starts": 32, "memory": 10_000, "target_sync": 50, "alpha": 1e-3,
            "gamma": 0.9}
"""The settings both learners share (our config's names)."""


class SingleRobot(gymnasium.Env):
    """Case 1 (one robot) as a Gymnasium env, through the AEC API of our env."""

    def __init__(self, case: int = 1):
        self.aec = warehouse_env.env(warehouse_env.paper_case(case))
        agent = self.aec.possible_agents[0]
        self.observation_space = self.aec.observation_space(agent)
        self.action_space = self.aec.action_space(agent)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.aec.reset(seed=seed)
        obs, _, _, _, info = self.aec.last()
        return obs, info

    def step(self, action):
        self.aec.step(int(action))
        obs, reward, terminated, truncated, info = self.aec.last()
        return obs, reward, terminated, truncated, info


def sb3_rate(steps: int, seed: int) -> float:
    """Agent steps per second of ``stable_baselines3.DQN`` on :class:`SingleRobot`."""
    from stable_baselines3 import DQN
    from stable_baselines3.common.logger import Logger

    model = DQN(
        "MlpPolicy", SingleRobot(), policy_kwargs={"net_arch": [24, 24]}, device="cpu", seed=seed,
        batch_size=SETTINGS["batch_size"], learning_starts=SETTINGS["learning_starts"],
        buffer_size=SETTINGS["memory"], target_update_interval=SETTINGS["target_sync"],
        learning_rate=SETTINGS["alpha"], gamma=SETTINGS["gamma"], train_freq=1, gradient_steps=1,
        exploration_initial_eps=0.9, exploration_final_eps=0.01, exploration_fraction=0.1,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - start)


def ours_rate(case: int, steps: int, seed: int) -> float:
    """Agent steps per second of our :class:`DQNLearner`, trained episode by episode until ``steps``."""
    learner = DQNLearner(warehouse_env.env(warehouse_env.paper_case(case)), DQNConfig(**SETTINGS), seed=seed)
    start = time.perf_counter()
    while learner.steps.sum() < steps:
        learner.learn(1, progress=False)
    return float(learner.steps.sum()) / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=10_000, help="agent steps per measurement (default: %(default)s)")
    parser.add_argument("--repeats", type=int, default=3, help="measurements per learner (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="seed of both learners (default: %(default)s)")
    args = parser.parse_args(argv)
    if args.steps < 100 or args.repeats < 1:
        parser.error("--steps must be >= 100 and --repeats >= 1")
    import torch
    from tqdm.auto import tqdm

    torch.set_num_threads(1)
    runs = {"sb3 DQN, case 1": lambda: sb3_rate(args.steps, args.seed),
            "ours, case 1": lambda: ours_rate(1, args.steps, args.seed),
            "ours, case 5 (4 robots)": lambda: ours_rate(5, args.steps, args.seed)}
    rates: dict[str, list[float]] = {name: [] for name in runs}
    with tqdm(total=args.repeats * len(runs), desc="measuring", unit="run") as bar:
        for _ in range(args.repeats):
            for name, run in runs.items():
                rates[name].append(run())
                bar.update(1)
    baseline = statistics.median(rates["sb3 DQN, case 1"])
    print(f"\nagent steps per second, median of {args.repeats} x {args.steps} steps "
          f"(torch {torch.__version__}, 1 thread)")
    print(f"{'learner':<26}{'steps/s':>10}{'vs sb3':>9}   all runs")
    for name, values in rates.items():
        median = statistics.median(values)
        print(f"{name:<26}{median:>10.0f}{median / baseline:>8.1f}x   {np.round(values).astype(int).tolist()}")


if __name__ == "__main__":
    main()
