"""Robot-steps per CPU second of the batch simulator against the AEC env, measured side by side.

Three sizes: the report's 10x10 map with 4 robots (``paper_case(5)``) and
random solvable maps of 32x32 with 16 robots and 64x64 with 64
(``WarehouseConfig.random(size, size, robots, density=0.1, seed=0)``), the
report's observation (``"paper"``), random actions, auto-reset included.
For each size the AEC env (``warehouse_env.env()``, one robot-step per
non-None ``step``) is measured first, then for K = 1, 64, 1024 and 8192
warehouses, each with both backends (``numpy``; ``numba``, the compiled
kernels, where numba is installed):

* ``core``: the batch core alone (``batch.play_cycle`` and ``batch.reset`` of
  finished warehouses): no observations, no infos;
* ``vector``: ``vector_env(...).step``: every robot's observation built every
  cycle, plus the infos.

Each figure is robot-steps per CPU second of this process (CPU time keeps the
other processes on a shared machine out), printed with its ratio to the AEC
env of the same run. ``obs B/step`` is the observation bytes written per
robot-step and ``obs GB/s`` what the last ``vector`` rate implies, which with the
gap between ``core`` and ``vector`` shows what observations cost.
``bytes/env`` is :attr:`VectorWarehouse.nbytes_per_env`. Batches whose arrays
would pass ``--max-gb`` are skipped and say so.

First, the start-up: a fresh process imports ``warehouse_env`` and makes its
first ``reset``, ``step`` and ``step_turn`` with the report's observation, then
with the other two modes and the action mask (so every kernel has run), with a
cold numba cache (an empty ``NUMBA_CACHE_DIR``: compilation), then again (the
cache on disk), and with the numpy backend; wall-clock seconds, CPU in brackets.

Comparisons with POGEMA's and jumanji's batch forms are out of scope here
(``benchmarks/env_throughput.py`` compares the AEC env with POGEMA and rware).

Run: ``python benchmarks/batch_throughput.py [--seconds S] [--quick] [--max-gb G]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from importlib.util import find_spec

import numpy as np

import warehouse_env
from warehouse_env import WarehouseConfig, batch, paper_case

SIZES = {
    "10x10x4": lambda: paper_case(5),
    "32x32x16": lambda: WarehouseConfig.random(32, 32, 16, 0.1, seed=0),
    "64x64x64": lambda: WarehouseConfig.random(64, 64, 64, 0.1, seed=0),
}
BATCHES = (1, 64, 1024, 8192)
BACKENDS = ("numpy", "numba") if find_spec("numba") is not None else ("numpy",)
START = """
import time
import numpy as np
import warehouse_env
for mode in ("paper", "channels", "local"):
    vec = warehouse_env.vector_env(num_envs=2, seed=0, backend="{backend}", observation=mode, action_mask=mode != "paper")
    vec.reset()
    vec.step(np.zeros((2, 4), dtype=np.int64))
    vec.step_turn(np.zeros(2, dtype=np.int64))
    print(time.perf_counter() - {start}, time.process_time(), flush=True)
"""


def timed(step, robot_steps_of, seconds: float) -> float:
    """Call ``step(j)`` for ``seconds`` of CPU time (at least 3 calls) after one untimed call (loading the
    kernels); robot-steps per CPU second."""
    step(0)
    start, done, calls = time.process_time(), 0, 1
    while calls < 4 or time.process_time() - start < seconds:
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


def start_seconds(backend: str, cache: str) -> str:
    """A fresh process's start with ``backend`` and numba's cache in ``cache``: report's mode, then every mode."""
    code = START.format(backend=backend, start=time.perf_counter())  # perf_counter counts from boot on Linux
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout
    (wall, cpu), _, (all_wall, all_cpu) = (map(float, line.split()) for line in out.split("\n")[:3])
    return f"{wall:5.1f} s ({cpu:.1f}) / {all_wall:5.1f} s ({all_cpu:.1f})"


def start_up() -> None:
    """Print the start-up times: numba with a cold cache, then cached, and numpy."""
    print("start (import, first reset/step/step_turn: report's mode / all modes, wall s (CPU s)):")
    with tempfile.TemporaryDirectory() as cache:
        if "numba" in BACKENDS:
            print(f"  numba, cold cache  {start_seconds('numba', cache)}")
            print(f"  numba, cached      {start_seconds('numba', cache)}")
        print(f"  numpy              {start_seconds('numpy', cache)}")


def core_rate(config: WarehouseConfig, num_envs: int, seconds: float, backend: str) -> float:
    """The batch core alone: cycles and auto-resets, no observations."""
    rules = batch.rules_of(config, backend)
    state = batch.new_state(rules, num_envs)
    everyone = np.arange(num_envs)
    batch.reset(rules, state, everyone, None)
    rewards = np.zeros((num_envs, config.n_robots))
    flags = np.zeros((2, num_envs, config.n_robots), dtype=bool)
    pool = action_pool(num_envs, config.n_robots)

    def cycle(j: int) -> int:
        moving = int((state.acting & ~state.done).sum())
        over = batch.play_cycle(rules, state, pool[j % 8], rewards, *flags)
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
    start_up()
    columns = "".join(f" {f'{part} {backend}':>19}" for part in ("core", "vector") for backend in BACKENDS)
    print(f"{'size':>9} {'K':>5} {'bytes/env':>10} {'obs B/step':>10}{columns} {'obs GB/s':>8}")
    for size in sizes:
        config = SIZES[size]()
        aec = aec_rate(config, seconds)
        print(f"{size:>9} {'AEC':>5} {'':>10} {'':>10} {aec:>14,.0f}  (the 1.0x of this size)")
        for num_envs in batches:
            vecs = [warehouse_env.vector_env(config, num_envs=num_envs, seed=0, backend=b) for b in BACKENDS]
            vec = vecs[0]
            need = vec.nbytes_per_env * num_envs / 1e9
            if need > args.max_gb:
                print(f"{size:>9} {num_envs:>5} {vec.nbytes_per_env:>10,} skipped: needs {need:.1f} GB > --max-gb")
                continue
            obs_bytes = vec._obs.nbytes // (num_envs * config.n_robots)
            rates = [core_rate(config, num_envs, seconds, b) for b in BACKENDS]
            rates += [vector_rate(v, seconds) for v in vecs]
            cells = "".join(f" {rate:>11,.0f} {rate / aec:>6.2f}x" for rate in rates)
            print(f"{size:>9} {num_envs:>5} {vec.nbytes_per_env:>10,} {obs_bytes:>10,}{cells} "
                  f"{rates[-1] * obs_bytes / 1e9:>8.2f}")
            del vec, vecs


if __name__ == "__main__":
    main()
