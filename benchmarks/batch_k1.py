"""One warehouse (K = 1), one robot's turn: what each way of running the rules costs, side by side.

The question behind the design: can the AEC env run on the batch core's rules
(one source for K = 1 and K = 8192) without getting slower? Measured on the
report's 10x10 map with 4 robots (``paper_case(5)``), random actions, nanoseconds
per turn (CPU time of this process, the best of ``--repeats``), each with its
ratio to the first row:

* ``core play_turn``: :meth:`warehouse_env.core.Warehouse.play_turn`, the K = 1
  core the AEC env drives (plain Python on lists and one int8 array);
* ``batch kernel, one turn``: :func:`warehouse_env.batch.kernels.step` at
  K = 1 playing one turn, without observations or infos: the compiled rules
  and numba's dispatch of the state, parameters and outputs (NamedTuples);
* ``batch kernel interpreted``: the same kernel's Python source
  (``kernels.step.py_func``, what a "write the rules once in numba's subset,
  interpret them at K = 1" design would run) at K = 1;
* ``vector_env step_turn``: a whole ``vector_env(num_envs=1).step_turn``
  (``copy=False``), the observation and infos included;
* ``env() step``: a whole AEC ``step`` + ``last`` (with the observation), for scale.

A finished episode resets (its cost is included in every row).

Run: ``python benchmarks/batch_k1.py [--turns N] [--repeats R]``.
"""

from __future__ import annotations

import argparse
import functools
import random
import sys
import time

import numpy as np

import warehouse_env
from warehouse_env import batch, paper_case


def per_turn(play, turns: int, repeats: int) -> float:
    """Best CPU nanoseconds per call of ``play(k)`` over ``repeats`` runs of ``turns`` calls."""
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        for k in range(turns):
            play(k)
        best = min(best, (time.process_time() - start) / turns * 1e9)
    return best


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--turns", type=int, default=100_000, help="turns per timed run")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per row (the best is kept)")
    args = parser.parse_args(argv)
    config = paper_case(5)
    actions = [random.Random(0).randrange(4) for _ in range(4096)]
    rows = []

    env = warehouse_env.env(config)
    env.reset(seed=0)
    world = env.world

    def core_turn(k):
        if world.play_turn(actions[k & 4095])[1] and not world.order:
            world.reset()

    rows.append(("core play_turn", per_turn(core_turn, args.turns, args.repeats)))
    from warehouse_env.batch import compiled, kernels

    params = compiled.params_of(config)
    state = batch.new_state(batch.rules_of(config), 1)
    everyone = np.arange(1)
    kernels.reset(everyone, state, False)
    outputs, finals = compiled.bare(state, params)
    column = [np.array([[a]], dtype=np.intp) for a in actions]

    def kernel_turn(k, step=kernels.step):
        step(everyone, 2, True, column[k & 4095], state, params, outputs, finals)

    kernel_turn(0)
    rows.append(("batch kernel, one turn", per_turn(kernel_turn, args.turns, args.repeats)))
    interpreted = functools.partial(kernel_turn, step=kernels.step.py_func)
    rows.append(("batch kernel interpreted", per_turn(interpreted, max(args.turns // 10, 1), args.repeats)))
    vec = warehouse_env.vector_env(config, num_envs=1, seed=0, copy=False)
    vec.reset()
    turns = [np.array([a]) for a in actions]
    rows.append(("vector_env step_turn", per_turn(lambda k: vec.step_turn(turns[k & 4095]), args.turns, args.repeats)))

    env.reset(seed=0)

    def aec_step(k):
        _, _, terminated, truncated, _ = env.last()
        env.step(None if terminated or truncated else actions[k & 4095])
        if not env.agents:
            env.reset()

    rows.append(("env() step", per_turn(aec_step, args.turns, args.repeats)))
    print(f"command: python benchmarks/batch_k1.py {' '.join(sys.argv[1:] if argv is None else argv)}".rstrip())
    print("paper_case(5), K = 1: CPU ns per turn (best of runs), ratio to the core's play_turn")
    base = rows[0][1]
    for name, ns in rows:
        print(f"  {name:<28}{ns:>10,.0f} ns  {ns / base:6.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
