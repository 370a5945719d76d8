"""PPO from RLlib (new API stack) on the warehouse: one policy shared by every robot, or one per robot.

    python examples/rllib_ppo.py                          # sampling in this process (num_env_runners=0)
    python examples/rllib_ppo.py --num-env-runners 2      # two sampling processes on this machine
    python examples/rllib_ppo.py --per-robot              # one policy per robot (policy_mapping_fn)
    python examples/rllib_ppo.py --address HEAD_IP:6379   # on a running Ray cluster

Without ``--address`` Ray runs on this machine only, every socket on
127.0.0.1 (``warehouse_env.integrations.rllib.init_ray``). The env is the
report's case 3 (two robots, four shelves) with 50 cycles, so a few
iterations show the return rising; the shared policy sees the ``channels``
observation, whose fourth plane is the robot's own delivery point, flattened
for RLlib's default MLP.
"""

from __future__ import annotations

import argparse
import os

import warehouse_env
from warehouse_env.integrations import rllib


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--num-env-runners", type=int, default=0,
                        help="sampling processes (0: sample in this process)")
    parser.add_argument("--address", default=None,
                        help="a running Ray cluster to join (HEAD_IP:6379 or auto); default: a local Ray on 127.0.0.1")
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--per-robot", action="store_true", help="one policy per robot instead of a shared one")
    parser.add_argument("--seed", type=int, default=0)
    return parser.parse_args(argv)


def build_config(*, num_env_runners: int = 0, per_robot: bool = False, seed: int = 0):
    """The ``PPOConfig``; call after Ray is up (``rllib.init_ray``), since it imports ray."""
    from ray.rllib.algorithms.ppo import PPOConfig

    env_config = {"config": warehouse_env.paper_case(3), "observation": "channels", "max_cycles": 50}
    robots = warehouse_env.paper_case(3).agents
    if per_robot:
        policies, mapping = set(robots), (lambda agent_id, episode, **kwargs: agent_id)
    else:
        policies, mapping = {"shared"}, (lambda agent_id, episode, **kwargs: "shared")
    return (
        PPOConfig()
        .environment(rllib.WarehouseMultiAgentEnv, env_config=env_config)
        .multi_agent(policies=policies, policy_mapping_fn=mapping)
        .env_runners(num_env_runners=num_env_runners)
        .training(train_batch_size_per_learner=2000, minibatch_size=250, num_epochs=6, lr=1e-3, gamma=0.98)
        .debugging(seed=seed)
    )


def train(algo, iterations: int) -> list[float]:
    """Run ``iterations`` training iterations; print and return each one's mean episode return (robots summed)."""
    means = []
    for i in range(iterations):
        result = algo.train()
        runners = result["env_runners"]
        mean = runners["episode_return_mean"]
        per_robot = ", ".join(f"{a} {r:.2f}" for a, r in sorted(runners["agent_episode_returns_mean"].items()))
        print(f"iteration {i + 1}: mean return {mean:7.2f} ({per_robot}; {runners['num_episodes']} episodes, "
              f"{int(result['num_env_steps_sampled_lifetime'])} env steps so far)", flush=True)
        means.append(mean)
    return means


def main(argv: list[str] | None = None) -> list[float]:
    args = parse_args(argv)
    ray = rllib.init_ray(args.address, num_cpus=None if args.address else max(os.cpu_count() or 1, args.num_env_runners))
    import torch

    # The networks are tiny: one thread is faster (Ray gives remote env runners OMP_NUM_THREADS=1 too).
    torch.set_num_threads(1)
    try:
        algo = build_config(num_env_runners=args.num_env_runners, per_robot=args.per_robot, seed=args.seed).build_algo()
        try:
            return train(algo, args.iterations)
        finally:
            algo.stop()
    finally:
        ray.shutdown()


if __name__ == "__main__":
    main()
