"""Many training runs in parallel processes, with one progress bar over all of them.

:func:`run_all` hands each :class:`warehouse_rl.experiments.RunSpec` to a
worker process that calls :func:`warehouse_rl.experiments.run_one`. Workers
are started with ``spawn`` and one torch thread each, so ``jobs`` processes
use ``jobs`` cores. Ctrl-C or SIGTERM reaches every worker (through a shared
event and its own signal handler), and each stops after its current episode
with a checkpoint that matches its log.
"""

from __future__ import annotations

import importlib
import multiprocessing
import sys
from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from pathlib import Path

from warehouse_env.validation import check_int
from warehouse_rl.experiments import RunSpec, finished_result, run_one
from warehouse_rl.runs import Stopped, StopRequest

_stop_event = None
"""Set by the parent process to ask every worker to stop after its current episode."""
_stop_request: StopRequest | None = None
"""SIGINT/SIGTERM in a worker: stop after the current episode (twice: at once)."""


def _should_stop() -> bool:
    return (_stop_event is not None and _stop_event.is_set()) or (
        _stop_request is not None and _stop_request.requested)


def _init_worker(stop_event) -> None:
    """One torch thread per worker process (when torch is installed); stop on the parent's word or a signal."""
    global _stop_event, _stop_request
    _stop_event = stop_event
    _stop_request = StopRequest(message=None).__enter__()
    try:
        torch = importlib.import_module("torch")
    except ModuleNotFoundError:
        return
    torch.set_num_threads(1)


def _work(spec: RunSpec, resume: bool) -> dict | None:
    """A worker's run: :func:`run_one`, stopping when the parent or a signal says so."""
    return run_one(spec, resume, should_stop=_should_stop)


def _logged_episodes(spec: RunSpec) -> int:
    """Episodes written so far to a run's log (its header and one row per agent each)."""
    try:
        with spec.log.open("rb") as f:
            lines = sum(1 for _ in f)
    except FileNotFoundError:
        return 0
    return min(max(lines - 1, 0) // spec.env_config.n_robots, spec.episodes)


def check_jobs(jobs) -> int:
    """``jobs`` (the number of processes) as an int >= 1, or a clear error."""
    return check_int("jobs", jobs, minimum=1)


def run_all(
    specs: Sequence[RunSpec], *, jobs: int = 2, progress: bool = True, desc: str = "training",
    resume: bool = False,
) -> list[dict]:
    """Run every spec in ``jobs`` worker processes; return the results in the order of ``specs``.

    The progress bar counts the episodes logged by all runs. The first run to
    fail stops the others and re-raises its error. ``resume``: a run whose
    folder holds the ``result.json`` of the same spec is not run again, and an
    unfinished one continues from its checkpoint. Ctrl-C (or SIGTERM) stops
    every run after its current episode with a checkpoint that matches its
    log, then raises ``KeyboardInterrupt``; a second Ctrl-C stops at once.
    Check the folders with :func:`warehouse_rl.experiments.claim_folders` first.
    """
    from tqdm.auto import tqdm

    check_jobs(jobs)
    if not specs:
        raise ValueError("no runs to do: give at least one case, seed or grid point")
    names = [Path(s.out).resolve() for s in specs]
    if len(set(names)) != len(names):
        raise ValueError("two runs share an output folder; give each run its own `out`")
    for spec in specs:
        Path(spec.out).mkdir(parents=True, exist_ok=True)
    results: list[dict | None] = [finished_result(s) if resume else None for s in specs]
    todo = [k for k, r in enumerate(results) if r is None]
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    total = sum(s.episodes for s in specs)
    with (
        StopRequest(message=None) as parent_stop,
        ProcessPoolExecutor(max_workers=max(1, min(jobs, len(todo))), mp_context=context,
                            initializer=_init_worker, initargs=(stop,)) as pool,
        tqdm(total=total, unit="ep", desc=desc, disable=not progress, smoothing=0.05) as bar,
    ):
        futures = {pool.submit(_work, specs[k], resume): k for k in todo}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_EXCEPTION)
            if parent_stop.requested and not stop.is_set():
                stop.set()
                for future in pending:
                    future.cancel()
                bar.write("stopping: every run ends its current episode and saves its checkpoint "
                          "(Ctrl-C again to stop at once)")
            for future in done:
                if future.cancelled():
                    continue
                if future.exception() is not None:
                    stop.set()
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise future.exception()
                results[futures[future]] = future.result()
            logged = sum(
                s.episodes if results[k] is not None else _logged_episodes(s) for k, s in enumerate(specs)
            )
            bar.update(max(0, logged - bar.n))
    if stop.is_set() or None in results:
        finished = sum(r is not None for r in results)
        print(f"stopped: {finished} of {len(specs)} runs finished, the others saved a checkpoint that matches "
              "their log; run the same command with --resume to continue", file=sys.stderr)
        raise Stopped
    return results
