"""Timing shared by the throughput benchmark and its peer workers (standard library only).

A driver is an endless iterator that does the stepping and yields how many
agent-steps it did since its last yield. :func:`timed_rate` warms the driver
up, then counts agent-steps against the process's CPU clock, so time the
operating system gives to other processes on a shared machine is not counted
(the wall-clock rate is reported beside it). The peer workers run in their
own virtual environments, so this module imports nothing but the standard
library.
"""

from __future__ import annotations

import json
import random
import sys
import time
from collections.abc import Iterator

ACTION_BLOCK = 1 << 16
"""Number of pre-generated actions; a power of two so drivers can wrap with a mask."""
CHECK_EVERY = 256
"""Agent-steps between two readings of the clock (reading the CPU clock costs ~0.5 us)."""


def _run(driver: Iterator[int], seconds: float) -> int:
    """Step ``driver`` for ``seconds`` of CPU time; return the agent-steps done up to the last clock reading."""
    clock = time.process_time
    end = clock() + seconds
    steps = pending = 0
    for n in driver:
        pending += n
        if pending >= CHECK_EVERY:
            steps += pending
            pending = 0
            if clock() >= end:
                return steps
    raise RuntimeError("a driver must be endless")


def timed_rate(driver: Iterator[int], seconds: float, warmup: float) -> dict:
    """Run ``driver`` for ``warmup`` CPU seconds, then time it for ``seconds``.

    Returns the agent-steps per CPU second (``rate``) and per wall second
    (``wall_rate``), the agent-steps counted and both durations. Resets done
    by the driver are inside the timed span.
    """
    _run(driver, warmup)
    cpu, wall = time.process_time(), time.perf_counter()
    steps = _run(driver, seconds)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    return {"rate": steps / cpu, "wall_rate": steps / wall, "agent_steps": steps,
            "cpu_seconds": cpu, "wall_seconds": wall}


def random_actions(seed: int, n_actions: int) -> list[int]:
    """``ACTION_BLOCK`` uniform actions in ``0..n_actions-1`` from a generator seeded with ``seed``."""
    rng = random.Random(seed)
    return [rng.randrange(n_actions) for _ in range(ACTION_BLOCK)]


def action_rows(seed: int, n_actions: int, width: int) -> list[tuple[int, ...]]:
    """The seeded actions of :func:`random_actions` cut into tuples of ``width`` (one per env step).

    The number of tuples is a power of two, so drivers can wrap with a mask.
    """
    flat = random_actions(seed, n_actions)
    count = 1 << ((len(flat) // width).bit_length() - 1)
    return [tuple(flat[k * width : (k + 1) * width]) for k in range(count)]


def versions(*packages: str) -> str:
    """``"name version, ..."`` of installed packages, for the report."""
    from importlib.metadata import version

    return ", ".join(f"{name} {version(name)}" for name in packages)


def serve(measure) -> None:
    """A peer worker's main loop: one JSON request per stdin line, one JSON answer per stdout line.

    A request is ``{"case": {...}, "seconds": s, "warmup": w, "seed": n}``;
    the answer is the list of result dicts ``measure(case, seconds, warmup,
    seed)`` returns. The worker exits when stdin closes.
    """
    for line in sys.stdin:
        request = json.loads(line)
        results = measure(request["case"], request["seconds"], request["warmup"], request["seed"])
        sys.stdout.write(json.dumps(results) + "\n")
        sys.stdout.flush()
