"""Soak: the batch simulator's resident memory stays flat over millions of robot-steps.

Steps ``vector_env`` at K = 1024 warehouses of the report's 10x10 map with 4
robots, a new random map at every reset (``random_maps=0.1``) and
``max_cycles=100`` so that warehouses auto-reset often, with random actions,
until 10 million robot-steps (moves of acting robots) have been taken. Prints
the process's peak resident set size (``resource.getrusage``) every
million robot-steps with the episodes finished so far, then the growth from
the report at one million (after the allocator's warm-up) to the end; it fails
(exit status 1) if that growth passes ``--max-growth-mb``.

Run: ``python benchmarks/batch_soak.py [--robot-steps N] [--num-envs K] [--max-growth-mb M]``.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time

import numpy as np

import warehouse_env
from warehouse_env import paper_case


def rss_mb() -> float:
    """Peak resident set size of this process so far, in MiB (a leak makes it grow)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024  # bytes on macOS, KiB elsewhere


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot-steps", type=int, default=10_000_000, help="at least 1,000,000")
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--max-growth-mb", type=float, default=4.0)
    args = parser.parse_args()
    vec = warehouse_env.vector_env(paper_case(5, random_maps=0.1, max_cycles=100), num_envs=args.num_envs, seed=0,
                                   copy=False)  # the simulator's own memory, without the copies it can return
    vec.reset()
    rng = np.random.default_rng(0)
    state = vec._state
    steps = episodes = 0
    next_report, first = 0, None
    start = time.perf_counter()
    while steps < args.robot_steps:
        steps += int((state.acting & ~state.done).sum())
        infos = vec.step(rng.integers(0, 4, (vec.num_envs, vec.num_robots), dtype=np.int8))[4]
        episodes += int(infos["episode_end"].sum())
        if steps >= next_report:
            rss = rss_mb()
            first = rss if first is None and steps >= 1_000_000 else first
            print(f"{steps:>12,} robot-steps {episodes:>8,} episodes  RSS {rss:8.1f} MiB  "
                  f"{time.perf_counter() - start:7.1f} s", flush=True)
            next_report += 1_000_000
    growth = rss_mb() - first
    print(f"RSS growth from the report at 1M robot-steps: {growth:+.1f} MiB over {steps:,} robot-steps, {episodes:,} episodes")
    return 0 if growth <= args.max_growth_mb else 1


if __name__ == "__main__":
    sys.exit(main())
