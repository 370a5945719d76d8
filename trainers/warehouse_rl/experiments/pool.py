"""Many training runs in parallel processes, with one progress bar over all of them.

:func:`run_all` hands each :class:`warehouse_rl.experiments.runner.RunSpec` to a
worker process that calls :func:`warehouse_rl.experiments.runner.run_one`. Workers
are started with ``spawn`` and one torch thread each, so ``jobs`` processes
use ``jobs`` cores. Ctrl-C or SIGTERM reaches every worker (through a shared
event and its own signal handler), and each stops after its current episode
with a checkpoint that matches its log.
"""

from __future__ import annotations

import importlib
import multiprocessing
import os
import sys
from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from pathlib import Path

from warehouse_env.validation import check_int
from warehouse_rl.common import COLUMNS
from warehouse_rl.experiments.runner import RunSpec, finished_result, run_one
from warehouse_rl.experiments.runs import Stopped, StopRequest
from warehouse_rl.progress import LatestLengths, StepBar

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


_MOVES = COLUMNS.index("moves")


def _work(spec: RunSpec, resume: bool) -> dict | None:
    """A worker's run: :func:`run_one`, stopping when the parent or a signal says so."""
    return run_one(spec, resume, should_stop=_should_stop)


class LoggedSteps:
    """The episodes and robot-steps (the sum of ``moves``) that a run's ``episodes.csv`` holds so far.

    Each :meth:`read` reads only what was appended since the last one (the
    whole log again when it was replaced, as a resumed run's cut-back log is);
    an episode counts once the rows of all its robots are in, and only the
    run's first ``spec.episodes`` count.
    """

    def __init__(self, spec: RunSpec):
        self.path, self.robots, self.episodes_planned = spec.log, spec.env_config.n_robots, spec.episodes
        self._start(None)

    def _start(self, inode: int | None) -> None:
        self._inode, self._offset, self._header, self._moves = inode, 0, True, []
        self.episodes, self.steps, self.latest = 0, 0, LatestLengths()

    def read(self) -> None:
        try:
            with self.path.open("rb") as f:
                stat = os.fstat(f.fileno())
                if stat.st_ino != self._inode or stat.st_size < self._offset:
                    self._start(stat.st_ino)
                f.seek(self._offset)
                data = f.read()
        except FileNotFoundError:
            self._start(None)
            return
        data = data[: data.rfind(b"\n") + 1]  # a line still being written waits for the next read
        self._offset += len(data)
        for line in data.splitlines():
            if self._header:
                self._header = False
                continue
            self._moves.append(int(line.split(b",")[_MOVES]))
            if len(self._moves) == self.robots:
                if self.episodes < self.episodes_planned:
                    self.episodes += 1
                    self.steps += self.latest.add(sum(self._moves))
                self._moves.clear()

    def finish(self) -> None:
        """The run is over (perhaps early, at its ``stop_at``): read its log a last time; no episode is left."""
        self.read()
        self.episodes_planned = self.episodes

    def steps_left(self, per_robot: float | None) -> float | None:
        """Robot-steps of the episodes left at the length of the run's latest; ``per_robot`` (steps per
        robot and episode of the other runs' latest) for a run without an episode yet."""
        left = self.episodes_planned - self.episodes
        if left > 0 and self.latest.mean() is None:
            return None if per_robot is None else left * per_robot * self.robots
        return self.latest.left(left)


def steps_left(runs: Sequence[LoggedSteps]) -> float | None:
    """The robot-steps the runs have left, estimated from each run's latest episodes (None: no episode yet)."""
    lengths = [r.latest.mean() / r.robots for r in runs if r.latest.mean() is not None]
    per_robot = sum(lengths) / len(lengths) if lengths else None
    left = [r.steps_left(per_robot) for r in runs]
    return None if None in left else sum(left)


def _show(bar: StepBar, runs: Sequence[LoggedSteps]) -> None:
    bar.episodes = sum(r.episodes_planned for r in runs)
    bar.show(sum(r.steps for r in runs), sum(r.episodes for r in runs), steps_left(runs))


def check_jobs(jobs) -> int:
    """``jobs`` (the number of processes) as an int >= 1, or a clear error."""
    return check_int("jobs", jobs, minimum=1)


def run_all(
    specs: Sequence[RunSpec], *, jobs: int = 2, progress: bool = True, desc: str = "training",
    resume: bool = False,
) -> list[dict]:
    """Run every spec in ``jobs`` worker processes; return the results in the order of ``specs``.

    The progress bar counts the robot-steps logged by all runs, its total
    re-estimated at every poll of their logs as the steps done plus, for each
    run, its episodes left times the mean length of its latest 10 episodes (a
    run not started yet: the other runs' latest length per robot); its postfix
    shows the episodes done (:mod:`warehouse_rl.progress`). The first run to
    fail stops the others and re-raises its error. ``resume``: a run whose
    folder holds the ``result.json`` of the same spec is not run again, and an
    unfinished one continues from its checkpoint. Ctrl-C (or SIGTERM) stops
    every run after its current episode with a checkpoint that matches its
    log, then raises ``KeyboardInterrupt``; a second Ctrl-C stops at once.
    Check the folders with :func:`warehouse_rl.experiments.runner.claim_folders` first.
    """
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
    runs = [LoggedSteps(s) for s in specs]
    for run, result in zip(runs, results):
        if result is None:
            run.read()
        else:
            run.finish()
    with (
        StopRequest(message=None) as parent_stop,
        ProcessPoolExecutor(max_workers=max(1, min(jobs, len(todo))), mp_context=context,
                            initializer=_init_worker, initargs=(stop,)) as pool,
        StepBar(sum(s.episodes for s in specs), desc=desc, disable=not progress, smoothing=0.05,
                initial=sum(r.steps for r in runs)) as bar,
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
                runs[futures[future]].finish()
            if progress:
                for run, result in zip(runs, results):
                    if result is None:
                        run.read()
                _show(bar, runs)
    if stop.is_set() or None in results:
        finished = sum(r is not None for r in results)
        print(f"stopped: {finished} of {len(specs)} runs finished, the others saved a checkpoint that matches "
              "their log; run the same command with --resume to continue", file=sys.stderr)
        raise Stopped
    return results
