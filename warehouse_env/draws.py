"""The lifelong tasks' random stream: counter-based draws that every execution computes to the same bits.

A draw is a pure function of four integers: the episode's ``key`` (one
64-bit number the env's seeded generator draws at ``reset``), the robot,
the robot's draw number and the number of choices. There is no generator
state to carry: the core (:class:`~warehouse_env.core.Warehouse`, in Python)
and the compiled batch kernel (:mod:`warehouse_env.batch.kernels`, with
numba's wrapping 64-bit integers) compute the same hash, so a delivery point
drawn in the middle of an episode in ``vector_env`` is the one ``env()``
draws. The hash is SplitMix64's finaliser (Steele, Lea and Flood, 2014)
applied twice; an index in ``range(m)`` is the top 32 bits times ``m``,
shifted down (Lemire's multiply-shift, unbiased enough for ``m`` far below
2**32, and exact to reproduce).
"""

from __future__ import annotations

from collections.abc import Sequence

MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15
"""SplitMix64's increment (2**64 over the golden ratio, odd)."""


def mix(x: int) -> int:
    """SplitMix64's finaliser of the 64-bit ``x``: a bijection whose every output bit depends on every input bit."""
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9 & MASK
    x = (x ^ (x >> 27)) * 0x94D049BB133111EB & MASK
    return x ^ (x >> 31)


def draw(key: int, robot: int, number: int, choices: int) -> int:
    """The ``number``-th draw of ``robot`` in the episode ``key``: an index in ``range(choices)``."""
    h = mix((mix((key + (robot + 1) * GOLDEN) & MASK) + number * GOLDEN) & MASK)
    return (h >> 32) * choices >> 32


def next_task(key: int, robot: int, number: int, tasks: Sequence, taken: Sequence) -> tuple[object, int]:
    """Robot ``robot``'s next delivery point: ``(cell, next draw number)``.

    Draws ``tasks[draw(key, robot, number, len(tasks))]``, then ``number + 1``
    and so on, until a cell not in ``taken`` comes up (rejection sampling:
    uniform over the tasks not taken). ``taken`` holds the robot's own cell
    and the other robots' delivery points; at least one task must not be
    taken (the config checks that there are more tasks than robots).
    """
    m = len(tasks)
    while True:
        cell = tasks[draw(key, robot, number, m)]
        number += 1
        if cell not in taken:
            return cell, number


def next_key(key: int) -> int:
    """The key of the episode after the episode ``key``, where ``reset`` is called without a seed."""
    return mix((key + GOLDEN) & MASK)


def first_key(rng) -> int:
    """An episode's key drawn from a numpy ``Generator`` (the env's, after a seeded ``reset``)."""
    return int(rng.integers(0, 1 << 63))
