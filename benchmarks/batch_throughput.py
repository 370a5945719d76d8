"""Robot-steps per CPU second of the batch simulator against the AEC env, POGEMA and jumanji, side by side.

Three sizes: the report's 10x10 map with 4 robots (``paper_case(5)``) and
random solvable maps of 32x32 with 16 robots and 64x64 with 64
(``WarehouseConfig.random(size, size, robots, density=0.1, seed=0)``), the
report's observation (``"paper"``), random actions, auto-reset included.
For each size the AEC env (``warehouse_env.env()``, one robot-step per
non-None ``step``) is measured first, then for K = 1, 64, 1024 and 8192
warehouses:

* ``core``: the compiled rules alone (``kernels.step`` playing cycles, with
  the kernel's auto-reset): no observations, no infos;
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
cache on disk); wall-clock seconds, CPU in brackets.

Then the peers, measured in the same run, each in its own virtual environment
(created on first use under ``.bench_venvs/`` by ``benchmarks/env_throughput.py``'s
``peer_python``) through a worker process (``benchmarks/_peers/``):

* ``POGEMA``: POGEMA's native multi-agent env (``pogema_v0(GridConfig(size=S,
  num_agents=N))``, its own obstacles at density 0.3 and 64-step horizon), one env: POGEMA
  1.4.0 has no batched form, so its figure does not depend on K; measured once per size;
* ``jumanji``: jumanji's ``RobotWarehouse`` (``jumanji.make("RobotWarehouse-v0")``
  with the ``RandomGenerator`` layout of ``JUMANJI``) in its ``VmapAutoResetWrapper``
  (``jax.vmap`` over K, auto-reset), a compiled ``jax.lax.scan`` over steps, on the CPU, for
  K up to ``--peer-max-k``; its compile time is printed apart, not in the rate (the CPU time
  of a process counts all its threads, XLA's too).

The last table gives, per size and K, the ``vector`` rate and its ratios to
POGEMA and to jumanji, and what limits
it: ``obs GB/s`` (the observation bytes that rate writes) beside ``fill GB/s``,
the rate at which ``ndarray.fill`` writes a buffer as big as one cycle's
observations (the memory's write speed at that size), and ``obs share``, the
part of the step's time that writing the observations at that speed would take.
``--skip-peers`` leaves the peers out (no virtual environments, no network);
``--mode`` gives the ``vector`` figures another observation mode (``channels``, ``local``).
The ``vector`` figures use ``vector_env(..., copy=False)`` (the buffers
themselves, no copies), the simulator's raw speed.

``--copy-cost`` measures only what ``copy=True`` (the default: every returned
array copied) costs against ``copy=False``, at K = 1024 on 10x10x4 with the
report's observation and with ``"channels"`` (``COPY_COST``):
both settings in turn, ``--rounds`` times each (best of each), their ratio,
and the bytes a call returns (``copy=True`` copies them all but the rows of
the ``final_*`` infos that are not valid, which it returns zeroed).

``--tasks-cost`` measures only what lifelong tasks cost against one-shot
tasks (``TASKS_COST``: K = 1024 on 10x10x4, the ``"channels"`` observation,
random actions, with and without the wait action), the settings in turn,
``--rounds`` times each (best of each), and the goal: lifelong at least
0.8x one-shot.

Run: ``python benchmarks/batch_throughput.py [--seconds S] [--quick] [--max-gb G] [--skip-peers]
[--peer-max-k K] [--mode M] [--copy-cost | --tasks-cost [--rounds R]]``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import warehouse_env
from warehouse_env import WarehouseConfig, batch, paper_case

if str(Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from _peers.venvs import PeerWorker, peer_python  # noqa: E402
from env_throughput import cases, warmup_for  # noqa: E402

SIZES = {
    "10x10x4": lambda: paper_case(5),
    "32x32x16": lambda: WarehouseConfig.random(32, 32, 16, 0.1, seed=0),
    "64x64x64": lambda: WarehouseConfig.random(64, 64, 64, 0.1, seed=0),
}
BATCHES = (1, 64, 1024, 8192)
JUMANJI = {
    "10x10x4": {"shelf_rows": 1, "column_height": 7, "shelf_columns": 3, "num_agents": 4, "request_queue_size": 4},
    "32x32x16": {"shelf_rows": 3, "column_height": 9, "shelf_columns": 11, "num_agents": 16,
                 "request_queue_size": 16},
    "64x64x64": {"shelf_rows": 7, "column_height": 8, "shelf_columns": 21, "num_agents": 64,
                 "request_queue_size": 64},
}
"""jumanji's ``RandomGenerator`` layout nearest each size: grids (rows x cols, ``((column_height + 1) *
shelf_rows + 2) x (3 * shelf_columns + 1)``) of 10x10, 32x34 and 65x64 (the rware layouts of
``env_throughput``), a request queue as long as the robots, sensor range 1."""
PEER_SEED = 0
GOAL = ("10x10x4", 1024, 250.0)
"""The goal: at K = 1024 on 10x10x4, ``vector`` at least 250x POGEMA native."""
COPY_COST = ("10x10x4", 1024, ("paper", "channels"))
"""Where ``--copy-cost`` measures ``copy=True`` against ``copy=False``: size, K, observation modes."""
TASKS_COST = ("10x10x4", 1024, "channels", 0.8)
"""Where ``--tasks-cost`` measures lifelong against one-shot tasks: size, K, observation mode, and the goal
(lifelong's rate at least this share of one-shot's)."""
START = """
import time
import numpy as np
import warehouse_env
for mode in ("paper", "channels", "local"):
    vec = warehouse_env.vector_env(num_envs=2, seed=0, observation=mode, action_mask=mode != "paper")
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


def start_seconds(cache: str) -> str:
    """A fresh process's start with numba's cache in ``cache``: report's mode, then every mode."""
    code = START.format(start=time.perf_counter())  # perf_counter counts from boot on Linux
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True, capture_output=True, text=True).stdout
    (wall, cpu), _, (all_wall, all_cpu) = (map(float, line.split()) for line in out.split("\n")[:3])
    return f"{wall:5.1f} s ({cpu:.1f}) / {all_wall:5.1f} s ({all_cpu:.1f})"


def start_up() -> None:
    """Print the start-up times: numba with a cold cache, then cached."""
    print("start (import, first reset/step/step_turn: report's mode / all modes, wall s (CPU s)):")
    with tempfile.TemporaryDirectory() as cache:
        print(f"  numba, cold cache  {start_seconds(cache)}")
        print(f"  numba, cached      {start_seconds(cache)}")


def core_rate(config: WarehouseConfig, num_envs: int, seconds: float) -> float:
    """The compiled rules alone: cycles and the kernel's auto-resets, no observations."""
    from warehouse_env.batch import compiled, kernels

    params = compiled.params_of(config)
    state = batch.new_state(batch.rules_of(config), num_envs)
    everyone = np.arange(num_envs)
    kernels.reset(everyone, state, False)
    outputs, finals = compiled.bare(state, params)
    pool = action_pool(num_envs, config.n_robots).astype(np.intp)

    def cycle(j: int) -> int:
        moving = int((state.acting & ~state.done).sum())
        kernels.step(everyone, 1, True, pool[j % 8], state, params, outputs, finals)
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


@contextlib.contextmanager
def peer_workers(skip: bool):
    """POGEMA's and jumanji's workers by name, their venvs set up first (none with ``skip``); closed on exit."""
    with contextlib.ExitStack() as stack:
        workers = {}
        for name in () if skip else ("pogema", "jumanji"):
            python = peer_python(name)
            workers[name] = PeerWorker(name, python, stack.enter_context(tempfile.TemporaryFile(mode="w+")))
            stack.callback(workers[name].close)
        yield workers


def pogema_rate(workers: dict, size: str, seconds: float) -> float:
    """POGEMA's native env at ``size`` (one env): agent-steps per CPU second of its worker."""
    case = next(c for c in cases() if c.name == size)
    results = workers["pogema"].measure(case, seconds, warmup_for(seconds), PEER_SEED)
    return next(r["rate"] for r in results if r["column"] == "pogema-native")


def jumanji_result(workers: dict, size: str, num_envs: int, seconds: float) -> dict:
    """jumanji's RobotWarehouse, ``num_envs`` warehouses vmapped: the worker's result (rate, compile time)."""
    case = SimpleNamespace(name=size, jumanji={**JUMANJI[size], "num_envs": num_envs})
    return workers["jumanji"].measure(case, seconds, warmup_for(seconds), PEER_SEED)[0]


def fill_gbps(nbytes: int, seconds: float) -> float:
    """GB per CPU second that ``ndarray.fill`` writes into an ``nbytes`` buffer: the memory's write speed."""
    buffer = np.empty(nbytes, dtype=np.int8)
    return timed(lambda j: buffer.fill(j & 1), lambda _: nbytes, seconds) / 1e9


def peer_table(rows: list[dict]) -> list[str]:
    """The last table: ``vector`` against the peers, and its observation traffic against the memory's speed.

    Each row has ``size``, ``num_envs``, ``vector`` (rate), ``obs_bytes`` (per robot-step), ``fill``
    (GB/s), ``pogema`` (rate or None) and ``jumanji`` (the worker's result or None).
    """
    lines = [f"{'size':>9} {'K':>5} {'vector':>14} {'POGEMA':>10} {'x POGEMA':>9} {'jumanji':>10} "
             f"{'x jumanji':>9} {'compile s':>9} {'obs GB/s':>8} {'fill GB/s':>9} {'obs share':>9}"]
    for row in rows:
        pogema, jumanji, vector = row["pogema"], row["jumanji"], row["vector"]
        obs = vector * row["obs_bytes"] / 1e9
        peers = (f"{pogema:>10,.0f} {vector / pogema:>8.1f}x" if pogema else f"{'-':>10} {'-':>9}")
        peers += (f" {jumanji['rate']:>10,.0f} {vector / jumanji['rate']:>8.1f}x {jumanji['compile_seconds']:>9.1f}"
                  if jumanji else f" {'-':>10} {'-':>9} {'-':>9}")
        lines.append(f"{row['size']:>9} {row['num_envs']:>5} {vector:>14,.0f} {peers} {obs:>8.2f} "
                     f"{row['fill']:>9.2f} {obs / row['fill']:>8.0%}")
    return lines


def goal_line(rows: list[dict]) -> str:
    """PASS/FAIL of ``GOAL`` on the table's rows (``not measured`` without POGEMA or that row)."""
    size, num_envs, target = GOAL
    row = next((r for r in rows if r["size"] == size and r["num_envs"] == num_envs and r["pogema"]), None)
    name = f"vector / POGEMA native at K = {num_envs} on {size}"
    if row is None:
        return f"goal: {name} >= {target:g}x: not measured"
    ratio = row["vector"] / row["pogema"]
    return f"goal: {name} >= {target:g}x: {'PASS' if ratio >= target else 'FAIL'} ({ratio:.1f}x)"


def measure_all(sizes: list[str], batches: tuple[int, ...], seconds: float, max_gb: float, peer_max_k: int,
                workers: dict, mode: str = "paper") -> list[dict]:
    """Print the start-up and the main table (``vector`` in observation ``mode``); return the rows of the peer
    table (peers where ``workers``)."""
    rows = []
    start_up()
    columns = "".join(f" {part:>19}" for part in ("core", "vector"))
    print(f"{'size':>9} {'K':>5} {'bytes/env':>10} {'obs B/step':>10}{columns} {'obs GB/s':>8}")
    for size in sizes:
        config = SIZES[size]()
        aec = aec_rate(config, seconds)
        print(f"{size:>9} {'AEC':>5} {'':>10} {'':>10} {aec:>14,.0f}  (the 1.0x of this size)")
        pogema = pogema_rate(workers, size, seconds) if workers else None
        for num_envs in batches:
            vec = warehouse_env.vector_env(config, num_envs=num_envs, seed=0, observation=mode, copy=False)
            need = vec.nbytes_per_env * num_envs / 1e9
            if need > max_gb:
                print(f"{size:>9} {num_envs:>5} {vec.nbytes_per_env:>10,} skipped: needs {need:.1f} GB > --max-gb")
                continue
            obs_bytes = int(np.prod(vec.observation_shape)) * vec.observation_dtype.itemsize
            rates = [core_rate(config, num_envs, seconds), vector_rate(vec, seconds)]
            cells = "".join(f" {rate:>11,.0f} {rate / aec:>6.2f}x" for rate in rates)
            print(f"{size:>9} {num_envs:>5} {vec.nbytes_per_env:>10,} {obs_bytes:>10,}{cells} "
                  f"{rates[-1] * obs_bytes / 1e9:>8.2f}")
            del vec
            jumanji = jumanji_result(workers, size, num_envs, seconds) if workers and num_envs <= peer_max_k else None
            rows.append({"size": size, "num_envs": num_envs, "vector": rates[-1], "obs_bytes": obs_bytes,
                         "fill": fill_gbps(obs_bytes * num_envs * config.n_robots, seconds / 4),
                         "pogema": pogema, "jumanji": jumanji})
    return rows


def returned_bytes(vec) -> int:
    """Bytes that one ``step`` of ``vec`` returns: observations, rewards, flags and infos."""
    result = vec.step(np.zeros((vec.num_envs, vec.num_robots), dtype=np.int64))
    return sum(a.nbytes for item in result for a in (item.values() if isinstance(item, dict) else [item]))


def copy_cost_table(seconds: float, rounds: int) -> list[str]:
    """``vector`` with ``copy=False`` and with ``copy=True`` at ``COPY_COST``, measured in turn ``rounds`` times
    (the best of each); their ratio and the bytes a call returns."""
    size, num_envs, modes = COPY_COST
    config = SIZES[size]()
    lines = [f"copy cost: vector_env(...).step at K = {num_envs} on {size}, robot-steps per CPU second "
             f"(best of {rounds}, the two settings in turn)",
             f"{'mode':>9} {'copy=False':>12} {'copy=True':>12} {'True/False':>10} {'returned KB/call':>16}"]
    for mode in modes:
        vecs = {copy: warehouse_env.vector_env(config, num_envs=num_envs, seed=0, observation=mode, copy=copy)
                for copy in (False, True)}
        best = best_of(vecs, seconds, rounds)
        lines.append(f"{mode:>9} {best[False]:>12,.0f} {best[True]:>12,.0f} "
                     f"{best[True] / best[False]:>9.2f}x {returned_bytes(vecs[True]) / 1e3:>16,.0f}")
    return lines


def best_of(vecs: dict, seconds: float, rounds: int) -> dict:
    """The best ``vector`` rate of each simulator of ``vecs``, measured in turn ``rounds`` times."""
    best = dict.fromkeys(vecs, 0.0)
    for _ in range(rounds):
        for key, vec in vecs.items():
            best[key] = max(best[key], vector_rate(vec, seconds))
    return best


def tasks_cost_table(seconds: float, rounds: int) -> list[str]:
    """``vector`` with one-shot and lifelong tasks at ``TASKS_COST`` (with and without the wait action), measured
    in turn ``rounds`` times (the best of each); the ratios to one-shot and the goal."""
    size, num_envs, mode, goal = TASKS_COST
    config = SIZES[size]()
    settings = {(tasks, wait): warehouse_env.vector_env(config, num_envs=num_envs, seed=0, observation=mode,
                                                        copy=False, tasks=tasks, wait_action=wait)
                for tasks in ("one-shot", "lifelong") for wait in (False, True)}
    best = best_of(settings, seconds, rounds)
    lines = [f"tasks cost: vector_env(..., copy=False).step at K = {num_envs} on {size}, observation {mode!r}, "
             f"robot-steps per CPU second (best of {rounds}, the settings in turn)",
             f"{'tasks':>9} {'wait':>5} {'rate':>12} {'x one-shot':>10}"]
    for (tasks, wait), rate in best.items():
        lines.append(f"{tasks:>9} {wait!s:>5} {rate:>12,.0f} {rate / best['one-shot', wait]:>9.2f}x")
    ratio = min(best["lifelong", wait] / best["one-shot", wait] for wait in (False, True))
    lines.append(f"goal: lifelong / one-shot >= {goal}: {'PASS' if ratio >= goal else 'FAIL'} ({ratio:.2f}x)")
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, help="CPU seconds per figure (default 1, 0.3 with --quick)")
    parser.add_argument("--quick", action="store_true", help="10x10x4 only, K up to 1024, 0.3 s per figure unless "
                        "--seconds")
    parser.add_argument("--max-gb", type=float, default=4.0, help="skip batches whose arrays need more")
    parser.add_argument("--skip-peers", action="store_true", help="leave POGEMA and jumanji out")
    parser.add_argument("--peer-max-k", type=int, default=1024, help="measure jumanji up to this K (default 1024)")
    parser.add_argument("--mode", choices=("paper", "channels", "local"), default="paper",
                        help="observation mode of the vector figures (default paper, the report's)")
    parser.add_argument("--copy-cost", action="store_true", help="only the cost of copy=True against copy=False "
                        "at K = 1024 on 10x10x4 (paper and channels observations)")
    parser.add_argument("--tasks-cost", action="store_true", help="only the cost of lifelong tasks against "
                        "one-shot ones at K = 1024 on 10x10x4 (channels observation)")
    parser.add_argument("--rounds", type=int, default=3, help="--copy-cost, --tasks-cost: measurements of each "
                        "setting, in turn (default 3, the best counts)")
    args = parser.parse_args(argv)
    seconds = args.seconds if args.seconds is not None else 0.3 if args.quick else 1.0
    if seconds <= 0 or args.max_gb <= 0 or args.peer_max_k < 1 or args.rounds < 1:
        parser.error("--seconds and --max-gb must be > 0, --peer-max-k and --rounds >= 1")
    if args.copy_cost:
        print("\n".join(copy_cost_table(seconds, args.rounds)))
        return
    if args.tasks_cost:
        print("\n".join(tasks_cost_table(seconds, args.rounds)))
        return
    sizes = ["10x10x4"] if args.quick else list(SIZES)
    batches = BATCHES[:3] if args.quick else BATCHES
    with peer_workers(args.skip_peers) as workers:
        rows = measure_all(sizes, batches, seconds, args.max_gb, args.peer_max_k, workers, args.mode)
    print()
    print("\n".join(peer_table(rows)))
    print(goal_line(rows))


if __name__ == "__main__":
    main()
