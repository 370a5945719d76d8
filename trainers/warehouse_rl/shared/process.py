"""The process-wide settings a shared-policy learner runs with, set for each of its calls and given back after.

Stable-Baselines3 draws from the process's global generators (torch's for
actions and network initialisation, numpy's for minibatches, Python's
``random`` when it seeds) and the learner trains with one torch thread. A
:class:`ProcessState` keeps the learner's own copy of these: ``with state():``
installs it, and on the way out keeps what the call left (so the learner's
next call goes on with the same streams, as if nothing had run in between)
and puts the caller's thread count and generators back.
"""

from __future__ import annotations

import contextlib
import random

import numpy as np
import torch

GENERATORS = {
    "torch": (torch.get_rng_state, torch.set_rng_state),
    "numpy": (np.random.get_state, np.random.set_state),
    "random": (random.getstate, random.setstate),
}
"""The process's global generators, by name: how to read and how to set each one's state."""


class ProcessState:
    """torch's thread count and the global torch, numpy and ``random`` generators of one learner.

    ``with state():`` swaps all three generators, ``with state("torch"):``
    only torch's (what ``predict`` draws from: reading and setting numpy's
    state costs more than a greedy action). Re-entrant: only the outermost
    ``with`` of nested ones (``evaluate`` calling ``predict``) swaps, and an
    inner one may name only generators the outer one swapped. Before its
    first ``with`` the learner's generators are whatever the process has
    then (the learner's constructor seeds them inside its first one).

    Arguments:
        threads: torch's thread count while the learner runs.
    """

    def __init__(self, threads: int = 1):
        self.threads = int(threads)
        self._mine: dict[str, object] = {}
        self._callers: dict[str, object] = {}
        self._swapped: tuple[str, ...] = ()
        self._depth = 0

    @contextlib.contextmanager
    def __call__(self, *generators: str):
        """Run the ``with`` body with this learner's thread count and ``generators`` (default: all)."""
        generators = generators or tuple(GENERATORS)
        if self._depth == 0:
            self._enter(generators)
        elif not set(generators) <= set(self._swapped):
            raise RuntimeError(f"a nested call needs the generators {generators}, the outer one swapped only "
                               f"{self._swapped}")
        self._depth += 1
        try:
            yield self
        finally:
            self._depth -= 1
            if self._depth == 0:
                self._exit()

    def _enter(self, generators: tuple[str, ...]) -> None:
        self._swapped = generators
        self._callers = {"threads": torch.get_num_threads()}
        for name in generators:
            get, put = GENERATORS[name]
            self._callers[name] = get()
            if name in self._mine:
                put(self._mine[name])
        if self.threads != self._callers["threads"]:
            torch.set_num_threads(self.threads)

    def _exit(self) -> None:
        for name in self._swapped:
            get, put = GENERATORS[name]
            self._mine[name] = get()
            put(self._callers[name])
        if torch.get_num_threads() != self._callers["threads"]:
            torch.set_num_threads(self._callers["threads"])
        self._callers, self._swapped = {}, ()
