"""RLlib env runners on one machine: env steps per second of PPO's sampling, per-env runners against vectorised ones.

The config is ``examples/rllib_ppo.py``'s (shared-policy PPO, the report's
case 3, 50 cycles) on a local Ray instance (every socket on 127.0.0.1), for
0, 1 and 2 env runners (``--runners``), in these kinds:

* ``per-env``: today's runner, RLlib's ``MultiAgentEnvRunner`` with one
  ``WarehouseMultiAgentEnv`` per runner (``num_envs_per_env_runner=1``), the
  baseline of every ratio;
* ``vector K``: ``warehouse_env.integrations.rllib_vector.WarehouseVectorEnvRunner``
  with ``num_envs_per_env_runner=K`` (``--num-envs``), K warehouses stepped
  per call by ``warehouse_env.vector_env``.

Each rate is env steps per second of ``runner.sample(num_timesteps=...)``
alone (``--steps`` env steps for the per-env kind, ``--vector-steps`` for the
vectorised ones; with remote runners each samples its share, in parallel).
Every algorithm is built first; then, round after round (``--repeats``),
each is measured in turn, so the ratios printed (each rate over ``per-env``
with the same runner count, and over ``per-env`` with 0 runners) come from
figures taken side by side in the same run.

Run: ``python benchmarks/rllib_runners.py [--repeats 3] [--steps 2000] [--vector-steps 8000]
[--num-envs 16 64] [--runners 0 1 2]`` (in a venv with ``warehouse-env[rllib]``).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import time
from pathlib import Path

from warehouse_env.integrations import rllib

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "rllib_ppo.py"


def load_example():
    spec = importlib.util.spec_from_file_location("rllib_ppo", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def sampling_rate(algo, steps: int) -> float:
    """Env steps per second of sampling ``steps`` env steps, split over the remote runners if any."""
    group = algo.env_runner_group
    remote = group.num_remote_env_runners()
    start = time.perf_counter()
    if remote:
        share = steps // remote
        counts = group.foreach_env_runner(
            lambda runner: sum(len(e) for e in runner.sample(num_timesteps=share, explore=True)),
            local_env_runner=False,
        )
    else:
        counts = [sum(len(e) for e in algo.env_runner.sample(num_timesteps=steps, explore=True))]
    return sum(counts) / (time.perf_counter() - start)


def build(example, kind: str, num_env_runners: int):
    config = example.build_config(num_env_runners=num_env_runners)
    if kind != "per-env":
        from warehouse_env.integrations import rllib_vector

        config = config.env_runners(env_runner_cls=rllib_vector.WarehouseVectorEnvRunner,
                                    num_envs_per_env_runner=int(kind.split()[1]))
    return config.build_algo()


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runners", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--num-envs", type=int, nargs="+", default=[16, 64], help="warehouses per vectorised runner")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=2000, help="env steps per per-env sampling measurement")
    parser.add_argument("--vector-steps", type=int, default=8000, help="env steps per vectorised measurement")
    args = parser.parse_args(argv)
    if 0 not in args.runners:
        parser.error("--runners must include 0, the baseline of the ratios")
    if min(args.runners) < 0 or min(args.num_envs) < 1 or args.repeats < 1 or min(args.steps, args.vector_steps) < 1:
        parser.error("--runners must be >= 0; --num-envs, --repeats, --steps and --vector-steps >= 1")
    kinds = ["per-env", *(f"vector {k}" for k in args.num_envs)]
    # Every algorithm's runners stay alive side by side (each asks Ray for 1 CPU).
    ray = rllib.init_ray(num_cpus=max(os.cpu_count() or 1, len(kinds) * sum(args.runners)))
    import torch

    torch.set_num_threads(1)
    example = load_example()
    cases = [(kind, n) for n in args.runners for kind in kinds]
    try:
        algos = {case: build(example, *case) for case in cases}
        try:
            for (kind, _), algo in algos.items():  # warm-up: first forward passes, first episodes
                sampling_rate(algo, 200 if kind == "per-env" else 1000)
            rates = {case: [] for case in cases}
            for _ in range(args.repeats):
                for (kind, n), algo in algos.items():
                    rates[kind, n].append(sampling_rate(algo, args.steps if kind == "per-env" else args.vector_steps))
        finally:
            for algo in algos.values():
                algo.stop()
    finally:
        ray.shutdown()
    medians = {case: statistics.median(r) for case, r in rates.items()}
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; medians of {args.repeats} repeats")
    print("| env runners | envs per runner | sampling (env steps/s) | ratio to per-env, same runners | ratio to per-env, 0 runners |")
    print("|---:|---|---:|---:|---:|")
    for (kind, n), rate in medians.items():
        print(f"| {n} | {kind} | {rate:.0f} | {rate / medians['per-env', n]:.2f} | {rate / medians['per-env', 0]:.2f} |")
    return medians


if __name__ == "__main__":
    main()
