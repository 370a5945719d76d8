"""Robot-steps per CPU second of the batch simulator against the AEC env, measured side by side.

Three sizes: the report's 10x10 map with 4 robots (``paper_case(5)``) and
random solvable maps of 32x32 with 16 robots and 64x64 with 64
(``WarehouseConfig.random(size, size, robots, density=0.1, seed=0)``), the
report's observation (``"paper"``), random actions, auto-reset included.
For each size the AEC env (``warehouse_env.env()``, one robot-step per
non-None ``step``) is measured first, then for K = 1, 64, 1024 and 8192
warehouses:

* ``core``: the batch core alone (``batch.play_cycle`` and ``batch.reset`` of
  finished warehouses): no observations, no infos;
* ``vector``: ``vector_env(...).step``: every robot's observation built every
  cycle, plus the infos.

Each figure is robot-steps per CPU second of this process (CPU time keeps the
other processes on a shared machine out), printed with its ratio to the AEC
env of the same run. ``obs B/step`` is the observation bytes written per
robot-step and ``obs GB/s`` what the ``vector`` rate implies, which with the
gap between ``core`` and ``vector`` shows what observations cost.
``bytes/env`` is :attr:`VectorWarehouse.nbytes_per_env`. Batches whose arrays
would pass ``--max-gb`` are skipped and say so.

Comparisons with POGEMA's and jumanji's batch forms are out of scope here
(``benchmarks/env_throughput.py`` compares the AEC env with POGEMA and rware).

Run: ``python benchmarks/batch_throughput.py [--seconds S] [--quick] [--max-gb G]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import warehouse_env
from warehouse_env import WarehouseConfig, batch, paper_case

SIZES = {
    "10x10x4": lambda: paper_case(5),
    "32x32x16": lambda: WarehouseConfig.random(32, 32, 16, 0.1, seed=0),
    "64x64x64": lambda: WarehouseConfig.random(64, 64, 64, 0.1, seed=0),
}
BATCHES = (1, 64, 1024, 8192)


def timed(step, robot_steps_of, seconds: float) -> float:
    """Call ``step(j)`` for ``seconds`` of CPU time (at least 3 calls); robot-steps per CPU second."""
    start, done, calls = time.process_time(), 0, 0
    while calls < 3 or time.process_time() - start < seconds:
        done += robot_steps_of(step(calls))
        calls += 1
    return done / (time.process_time() - start)


def aec_rate(config: WarehouseConfig, seconds: float) -> float:
    """The AEC env, random actions, reset after each episode."""
    env = warehouse_env.env(config)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 4, 4096).tolist()

    def turn(j: int) -> int:
        if not env.agents:
            env.reset()
        agent = env.agent_selection
        if env.terminations[agent] or env.truncations[agent]:
            env.step(None)
            return 0
        env.step(actions[j % 4096])
        return 1

    return timed(turn, int, seconds)


def action_pool(num_envs: int, n_robots: int) -> np.ndarray:
    """Eight int8 ``(num_envs, n_robots)`` batches of random actions, cycled through."""
    return np.random.default_rng(0).integers(0, 4, (8, num_envs, n_robots), dtype=np.int8)


def core_rate(config: WarehouseConfig, num_envs: int, seconds: float) -> float:
    """The batch core alone: cycles and auto-resets, no observations."""
    rules = batch.rules_of(config)
    state = batch.new_state(rules, num_envs)
    everyone = np.arange(num_envs)
    batch.reset(rules, state, everyone, None)
    rewards = np.zeros((num_envs, config.n_robots))
    pool = action_pool(num_envs, config.n_robots)

    def cycle(j: int) -> int:
        moving = int((state.acting & ~state.done).sum())
        batch.play_cycle(rules, state, pool[j % 8], rewards)
        over = np.flatnonzero(~state.acting.any(axis=1))
        if over.size:
            batch.reset(rules, state, over, None)
        return moving

    return timed(cycle, int, seconds)


def vector_rate(vec, seconds: float) -> float:
    """``vector_env.step`` with random actions."""
    vec.reset(seed=0)
    state = vec._state
    pool = action_pool(vec.num_envs, vec.num_robots)

    def cycle(j: int) -> int:
        moving = int((state.acting & ~state.done).sum())
        vec.step(pool[j % 8])
        return moving

    return timed(cycle, int, seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="CPU seconds per figure")
    parser.add_argument("--quick", action="store_true", help="10x10x4 only, K up to 1024, 0.3 s per figure")
    parser.add_argument("--max-gb", type=float, default=4.0, help="skip batches whose arrays need more")
    args = parser.parse_args()
    seconds = 0.3 if args.quick else args.seconds
    sizes = ["10x10x4"] if args.quick else list(SIZES)
    batches = BATCHES[:3] if args.quick else BATCHES
    print(f"{'size':>9} {'K':>5} {'bytes/env':>10} {'obs B/step':>10} {'core':>18} {'vector':>18} {'obs GB/s':>8}")
    for size in sizes:
        config = SIZES[size]()
        aec = aec_rate(config, seconds)
        print(f"{size:>9} {'AEC':>5} {'':>10} {'':>10} {aec:>14,.0f}  (the 1.0x of this size)")
        for num_envs in batches:
            vec = warehouse_env.vector_env(config, num_envs=num_envs, seed=0)
            need = vec.nbytes_per_env * num_envs / 1e9
            if need > args.max_gb:
                print(f"{size:>9} {num_envs:>5} {vec.nbytes_per_env:>10,} skipped: needs {need:.1f} GB > --max-gb")
                continue
            obs_bytes = vec._obs.nbytes // (num_envs * config.n_robots)
            core, vector = core_rate(config, num_envs, seconds), vector_rate(vec, seconds)
            print(f"{size:>9} {num_envs:>5} {vec.nbytes_per_env:>10,} {obs_bytes:>10,} "
                  f"{core:>11,.0f} {core / aec:>5.2f}x {vector:>11,.0f} {vector / aec:>5.2f}x "
                  f"{vector * obs_bytes / 1e9:>8.2f}")
            del vec


if __name__ == "__main__":
    main()
