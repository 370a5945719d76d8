"""Many training runs in parallel processes, with one progress bar over all their episodes.

``warehouse-rl reproduce``, ``warehouse-rl sweep`` and the scaling study
describe each run as a :class:`RunSpec` and hand the list to :func:`run_all`.
Each run trains one learner from ``trainers.registry`` with its own seed, logs
every episode to ``<out>/episodes.csv`` and ends with a greedy evaluation.
Workers are started with ``spawn`` and one torch thread each, so ``jobs``
processes use ``jobs`` cores.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import multiprocessing
import time
from collections.abc import Sequence
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from trainers.analysis import episodes_to_reach, last_window_means
from trainers.common import read_log
from warehouse_env.config import WarehouseConfig


@dataclass(frozen=True)
class RunSpec:
    """One training run: which learner, on which warehouse, for how long, logged where."""

    algorithm: str
    """A key of ``trainers.registry.ALGORITHMS``."""
    env_config: WarehouseConfig
    """The warehouse to train in."""
    learner_config: object
    """The learner's config dataclass (for example a ``QConfig``)."""
    seed: int
    """Seeds the learner (and through it every random draw of the run)."""
    episodes: int
    """Training episodes."""
    out: Path
    """Folder of the run: ``episodes.csv`` goes here."""
    window: int = 100
    """Episodes at the end of training averaged in the result's ``last``."""
    eval_episodes: int = 1
    """Greedy evaluation episodes after training."""
    stop_at: float | None = None
    """None: train all ``episodes``. A reward per agent: stop early, at the end
    of a chunk of ``chunk`` episodes, once the trailing mean over ``window``
    episodes of the reward per agent has reached it."""
    chunk: int = 25
    """Episodes between the checks of ``stop_at``."""

    @property
    def log(self) -> Path:
        """The run's ``episodes.csv``."""
        return Path(self.out) / "episodes.csv"

    @property
    def result_file(self) -> Path:
        """The run's ``result.json``: what :func:`run_one` returned, with the spec it ran."""
        return Path(self.out) / "result.json"

    def key(self) -> str:
        """Everything that determines the run's outcome, as text (``out`` aside)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "out"}
        return repr(sorted(fields.items()))


def run_one(spec: RunSpec) -> dict:
    """Train and evaluate one run; return its seed, episodes trained, last-window means, greedy rows,
    wall-clock and CPU seconds.

    ``last`` is ``{agent: {metric: mean over the last window}}``; ``greedy`` the
    rows of :meth:`evaluate` (one per agent and evaluation episode).
    """
    from trainers.registry import ALGORITHMS
    from warehouse_env import env as make_env

    start, cpu = time.perf_counter(), time.process_time()
    learner = ALGORITHMS[spec.algorithm](make_env(spec.env_config), config=spec.learner_config, seed=spec.seed)
    if spec.stop_at is None:
        learner.learn(spec.episodes, log=spec.log, progress=False)
    else:
        done = 0
        while done < spec.episodes:
            learner.learn(min(spec.chunk, spec.episodes - done), log=spec.log, progress=False)
            done = min(done + spec.chunk, spec.episodes)
            if episodes_to_reach(read_log(spec.log), spec.stop_at, spec.window) is not None:
                break
    greedy = learner.evaluate(episodes=spec.eval_episodes)
    result = {
        "seed": spec.seed,
        "episodes": learner.episodes_done,
        "last": last_window_means(read_log(spec.log), spec.window),
        "greedy": greedy,
        "seconds": round(time.perf_counter() - start, 2),
        "cpu_seconds": round(time.process_time() - cpu, 2),
    }
    spec.result_file.write_text(json.dumps({"spec": spec.key(), "result": result}))
    return result


def finished_result(spec: RunSpec) -> dict | None:
    """The result a finished run of exactly this spec left in its folder, or None."""
    try:
        saved = json.loads(spec.result_file.read_text())
    except (FileNotFoundError, ValueError):
        return None
    return saved["result"] if saved.get("spec") == spec.key() else None


def _init_worker() -> None:
    """One torch thread per worker process (when torch is installed)."""
    try:
        torch = importlib.import_module("torch")
    except ModuleNotFoundError:
        return
    torch.set_num_threads(1)


def _logged_episodes(spec: RunSpec) -> int:
    """Episodes written so far to a run's log (its header and one row per agent each)."""
    try:
        with spec.log.open("rb") as f:
            lines = sum(1 for _ in f)
    except FileNotFoundError:
        return 0
    return min(max(lines - 1, 0) // spec.env_config.n_robots, spec.episodes)


def check_jobs(jobs) -> int:
    """``jobs`` as a positive int, or a clear error."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive number of processes, got {jobs!r}")
    return jobs


def run_all(
    specs: Sequence[RunSpec], *, jobs: int = 2, progress: bool = True, desc: str = "training",
    resume: bool = False,
) -> list[dict]:
    """Run every spec in ``jobs`` worker processes; return the results in the order of ``specs``.

    The progress bar counts the episodes logged by all runs. The first run to
    fail stops the others and re-raises its error. ``resume``: a run whose
    folder holds the ``result.json`` of the same spec is not run again.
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
    total = sum(s.episodes for s in specs)
    with (
        ProcessPoolExecutor(max_workers=max(1, min(jobs, len(todo))), mp_context=context,
                            initializer=_init_worker) as pool,
        tqdm(total=total, unit="ep", desc=desc, disable=not progress, smoothing=0.05) as bar,
    ):
        futures = {pool.submit(run_one, specs[k]): k for k in todo}
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=1.0, return_when=FIRST_EXCEPTION)
            for future in done:
                if future.exception() is not None:
                    pool.shutdown(wait=False, cancel_futures=True)
                    raise future.exception()
                results[futures[future]] = future.result()
            logged = sum(
                s.episodes if results[k] is not None else _logged_episodes(s) for k, s in enumerate(specs)
            )
            bar.update(logged - bar.n)
    return results
