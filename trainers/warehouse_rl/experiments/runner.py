"""Training runs described as data: a :class:`RunSpec`, its folder, and :func:`run_one`, which does one run.

``warehouse-rl reproduce``, ``warehouse-rl sweep`` and the scaling study
describe each run as a :class:`RunSpec`, check the folders with
:func:`claim_folders` and hand the list to :func:`warehouse_rl.experiments.pool.run_all`.
Each run trains one learner from ``warehouse_rl.experiments.registry`` with its own seed,
logs every episode to ``<out>/episodes.csv`` and ends with a greedy
evaluation.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from warehouse_env.config import WarehouseConfig
from warehouse_rl.common import read_log, require
from warehouse_rl.experiments.analysis import episodes_to_reach, last_window_means
from warehouse_rl.experiments.runs import (
    DEFAULT_CHECKPOINT_EVERY,
    existing,
    remove,
    resume_learner,
    train_to,
)
from warehouse_rl.files import write_text


@dataclass(frozen=True)
class RunSpec:
    """One training run: which learner, on which warehouse, for how long, logged where."""

    algorithm: str
    """A key of ``warehouse_rl.experiments.registry.ALGORITHMS``."""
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
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY
    """Episodes between the run's checkpoints (0: only at the end and when stopped); not a setting of the
    outcome, so left out of :meth:`key`."""

    @property
    def log(self) -> Path:
        """The run's ``episodes.csv``."""
        return Path(self.out) / "episodes.csv"

    @property
    def result_file(self) -> Path:
        """The run's ``result.json``: what :func:`run_one` returned, with the spec it ran."""
        return Path(self.out) / "result.json"

    @property
    def settings_file(self) -> Path:
        """The run's ``run.json``: its :func:`settings`, written when it starts."""
        return Path(self.out) / "run.json"

    def key(self) -> str:
        """Everything that determines the run's outcome, as text (``out`` aside)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in _NOT_SETTINGS}
        return repr(sorted(fields.items()))


def settings(spec: RunSpec) -> dict:
    """Everything that determines the run's outcome (``out`` and ``checkpoint_every`` aside), as JSON data."""
    fields = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec) if f.name not in _NOT_SETTINGS}
    for name in ("env_config", "learner_config"):
        fields[name] = dataclasses.asdict(fields[name])
    return json.loads(json.dumps(fields, default=str))


_NOT_SETTINGS = ("out", "checkpoint_every")


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """``name: old -> new`` for every entry that differs, nested dicts named by their path."""
    found = []
    for name in sorted(set(old) | set(new)):
        a, b = old.get(name), new.get(name)
        if isinstance(a, dict) and isinstance(b, dict):
            found += _differences(a, b, f"{prefix}{name}.")
        elif a != b:
            found.append(f"{prefix}{name}: {a!r} -> {b!r}")
    return found


def _never() -> bool:
    return False


def run_one(spec: RunSpec, resume: bool = False, should_stop: Callable[[], bool] = _never) -> dict | None:
    """Train and evaluate one run; return its seed, episodes trained, last-window means, greedy rows,
    wall-clock and CPU seconds; None when it was asked to stop first (its checkpoint then matches its log).

    ``last`` is ``{agent: {metric: mean over the last window}}``; ``greedy`` the
    rows of :meth:`evaluate` (one per agent and evaluation episode).
    ``resume``: continue from the checkpoint in the run's folder, if any.
    ``should_stop()``: asked before the run and after every episode (a worker
    of :func:`warehouse_rl.experiments.pool.run_all` asks whether it was told to stop).
    """
    from warehouse_env import env as make_env
    from warehouse_rl.experiments.registry import ALGORITHMS

    if should_stop():
        return None
    start, cpu = time.perf_counter(), time.process_time()
    cls = ALGORITHMS[spec.algorithm]
    env = make_env(spec.env_config)
    checkpoint = spec.out / f"checkpoint{cls.checkpoint_suffix}"
    learner = resume_learner(cls, checkpoint, spec.log, env) if resume else None
    if learner is None:
        remove([spec.result_file, checkpoint])
        write_text(spec.settings_file, json.dumps(settings(spec), indent=1))
        learner = cls(env, config=spec.learner_config, seed=spec.seed)

    def reached() -> bool:
        done = learner.episodes_done
        return (spec.stop_at is not None and done > 0 and done % spec.chunk == 0
                and episodes_to_reach(read_log(spec.log), spec.stop_at, spec.window) is not None)

    while learner.episodes_done < spec.episodes and not reached():
        end = spec.episodes if spec.stop_at is None else \
            min((learner.episodes_done // spec.chunk + 1) * spec.chunk, spec.episodes)
        if not train_to(learner, end, checkpoint=checkpoint, log=spec.log, checkpoint_every=spec.checkpoint_every,
                        should_stop=should_stop):
            return None
    greedy = learner.evaluate(episodes=spec.eval_episodes)
    result = {
        "seed": spec.seed,
        "episodes": learner.episodes_done,
        "last": last_window_means(read_log(spec.log), spec.window),
        "greedy": greedy,
        "seconds": round(time.perf_counter() - start, 2),
        "cpu_seconds": round(time.process_time() - cpu, 2),
    }
    write_text(spec.result_file, json.dumps({"spec": spec.key(), "result": result}))
    return result


def finished_result(spec: RunSpec) -> dict | None:
    """The result a finished run of exactly this spec left in its folder, or None."""
    try:
        saved = json.loads(spec.result_file.read_text())
    except (FileNotFoundError, ValueError):
        return None
    return saved["result"] if isinstance(saved, dict) and saved.get("spec") == spec.key() else None


RUN_FILES = ("episodes.csv", "result.json", "run.json", "checkpoint.*")
"""What a run writes into its folder."""


def claim_folders(specs: Sequence[RunSpec], *, root: Path, outputs: Sequence[str] = (), force: bool,
                  resume: bool) -> None:
    """Check, before anything runs, that the runs may write their folders under ``root``.

    Without ``force`` or ``resume`` any file a run or the command (``outputs``,
    names or patterns under ``root``) would write is refused. With ``resume``
    a run folder that holds a run of other settings is refused. With
    ``force`` those files are deleted (nothing else is).
    """
    require("tqdm")  # run_all's progress bar: fail before --force deletes anything
    found = [p for name in outputs for p in root.glob(name) if p.is_file()] if root.is_dir() else []
    for spec in specs:
        found += existing(Path(spec.out), RUN_FILES)
    if found and not force and not resume:
        shown = ", ".join(str(p.relative_to(root)) if p.is_relative_to(root) else str(p) for p in found[:3])
        more = f" and {len(found) - 3} more files" if len(found) > 3 else ""
        raise ValueError(f"--out {root} already holds {shown}{more}: pass --resume to continue those runs, "
                         "--force to replace them, or give another --out")
    if force:
        if resume:
            raise ValueError("--resume continues the runs in --out and --force replaces them: give one of them")
        remove(found)
        return
    for spec in specs:
        if spec.settings_file.exists():
            try:
                old = json.loads(spec.settings_file.read_text())
            except ValueError:
                old = {}
            changed = _differences(old, settings(spec))
            if changed:
                raise ValueError(f"--resume: {spec.out} holds a run of other settings ({'; '.join(changed[:3])}): "
                                 "run the command with the settings it had, --force to replace it, or another --out")
        elif spec.result_file.exists() and finished_result(spec) is None:
            raise ValueError(f"--resume: {spec.out} holds the result of a run of other settings: run the command "
                             "with the settings it had, --force to replace it, or another --out")
