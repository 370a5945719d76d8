"""RLlib env runners on one machine: env steps per second with 0, 1 and 2 env runners.

The config is ``examples/rllib_ppo.py``'s (shared-policy PPO, the report's
case 3, 2000 env steps per training iteration) on a local Ray instance
(every socket on 127.0.0.1). Two rates per runner count:

* sampling: env steps per second of sampling alone (the runners sample
  ``--steps`` env steps together, in parallel; with 0 runners the driver does);
* training: env steps per second of whole ``algo.train()`` iterations
  (sampling, then the PPO update in the driver).

The three algorithms are built first and measured in turn, round after round
(``--repeats``, training rounds first, then sampling rounds), and the medians
are printed with their ratio to 0 runners, so the ratios come from figures
taken side by side on the same machine.

Run: ``python benchmarks/rllib_runners.py [--repeats 3] [--steps 2000] [--runners 0 1 2]``
(in a venv with ``warehouse-env[rllib]``).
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


def training_rate(algo) -> float:
    """Env steps per second of one ``algo.train()`` iteration."""
    start = time.perf_counter()
    result = algo.train()
    return result["env_runners"]["num_env_steps_sampled"] / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runners", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=2000, help="env steps per sampling measurement")
    args = parser.parse_args(argv)
    if 0 not in args.runners:
        parser.error("--runners must include 0, the baseline of the ratios")
    # Every algorithm's runners stay alive side by side (each asks Ray for 1 CPU).
    ray = rllib.init_ray(num_cpus=max(os.cpu_count() or 1, sum(args.runners)))
    import torch

    torch.set_num_threads(1)
    example = load_example()
    try:
        algos = {n: example.build_config(num_env_runners=n).build_algo() for n in args.runners}
        try:
            for algo in algos.values():  # warm-up: first forward passes, first episodes
                training_rate(algo)
            rates = {n: {"sampling": [], "training": []} for n in args.runners}
            # Training first: a runner's sampled-steps count would include the sampling rounds' steps.
            for _ in range(args.repeats):
                for n, algo in algos.items():
                    rates[n]["training"].append(training_rate(algo))
            for _ in range(args.repeats):
                for n, algo in algos.items():
                    rates[n]["sampling"].append(sampling_rate(algo, args.steps))
        finally:
            for algo in algos.values():
                algo.stop()
    finally:
        ray.shutdown()
    medians = {n: {k: statistics.median(v) for k, v in r.items()} for n, r in rates.items()}
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; medians of {args.repeats} repeats")
    print("| env runners | sampling (env steps/s) | ratio | training (env steps/s) | ratio |")
    print("|---:|---:|---:|---:|---:|")
    base = medians[0]
    for n, m in medians.items():
        print(f"| {n} | {m['sampling']:.0f} | {m['sampling'] / base['sampling']:.2f} "
              f"| {m['training']:.0f} | {m['training'] / base['training']:.2f} |")
    return medians


if __name__ == "__main__":
    main()
