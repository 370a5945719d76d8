"""Run folders: atomic writes, refusing to overwrite, checkpoints that match the log, clean stops.

Every command that trains writes into a folder that it owns. The rules,
shared by ``warehouse-rl train``, ``evaluate``, ``reproduce`` and ``sweep``:

- A file is written under a temporary name beside it and renamed into place
  (:func:`atomic_file`), so a process killed mid-write leaves the previous
  version whole.
- A folder that holds a file the command would write is refused unless the
  user says ``--resume`` (continue) or ``--force`` (replace)
  (:func:`refuse_existing`).
- Training checkpoints every ``checkpoint_every`` episodes and when it is
  stopped (:func:`train_to`). The log is appended episode by episode; on
  resume it is cut back to the episodes of the checkpoint (:func:`trim_log`),
  which the resumed run then plays again exactly as before, so the log never
  holds a duplicate or a gap.
- SIGINT and SIGTERM ask training to stop after the current episode
  (:class:`StopRequest`); a second signal stops at once, and the last
  checkpoint stands.
"""

from __future__ import annotations

import contextlib
import csv
import signal
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from warehouse_rl.common import COLUMNS
from warehouse_rl.files import atomic_file

DEFAULT_CHECKPOINT_EVERY = 100
"""Episodes between the checkpoints of a training run (the ``--checkpoint-every`` default)."""


def check_folder(out: str | Path, option: str = "--out") -> Path:
    """``out`` as a Path, or a clear error when it names something that is not a folder."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{option} {out} is a file, not a folder: give the path of a folder (new or existing)")
    return out


def existing(out: Path, names: Iterable[str], option: str = "--out") -> list[Path]:
    """The paths among ``out / name`` (glob patterns allowed) that exist, sorted; an error if ``out`` is a file."""
    check_folder(out, option)
    return sorted({p for name in names for p in out.glob(name)})


def refuse_existing(out: Path, names: Iterable[str], *, force: bool, resume: bool | None,
                    option: str = "--out") -> list[Path]:
    """The paths among ``out / name`` (glob patterns allowed) that exist; an error if any does and
    neither ``force`` nor ``resume`` is set.

    ``resume=None``: the command has no ``--resume``, so the error offers only ``--force``.
    """
    found = existing(out, names, option)
    if found and not force and not resume:
        shown = ", ".join(p.name for p in found[:4]) + (f" and {len(found) - 4} more" if len(found) > 4 else "")
        how = "pass --force to replace them" if resume is None else \
            "pass --resume to continue, --force to replace them"
        raise ValueError(f"{option} {out} already holds {shown}: {how}, or give another {option}")
    return found


def remove(paths: Iterable[Path]) -> None:
    """Delete files (what ``--force`` replaces); folders are left alone."""
    for path in paths:
        if path.is_file() or path.is_symlink():
            path.unlink()


def trim_log(path: Path, episodes: int) -> None:
    """Cut the ``episodes.csv`` at ``path`` back to its first ``episodes`` episodes (atomically).

    Rows of later episodes, and a last line that a killed process left
    unfinished, are dropped. An error if the log lacks any of those episodes.
    """
    if not path.exists():
        if episodes:
            raise ValueError(f"{path} is missing, but the checkpoint beside it has {episodes} episodes; "
                             "start the run again with --force")
        return
    kept: list[str] = []
    seen: set[int] = set()
    with path.open(newline="", encoding="utf-8") as f:
        header = f.readline()
        if header.rstrip("\r\n").split(",") != list(COLUMNS):
            raise ValueError(f"{path} is not an episodes.csv of warehouse-rl (its header is {header.strip()!r})")
        for line in f:
            fields = next(csv.reader([line])) if line.endswith("\n") else []
            if len(fields) != len(COLUMNS) or not fields[0].isdigit() or int(fields[0]) >= episodes:
                break
            seen.add(int(fields[0]))
            kept.append(line)
    if seen != set(range(episodes)):
        raise ValueError(f"{path} holds {len(seen)} of the {episodes} episodes of the checkpoint beside it; "
                         "start the run again with --force")
    with atomic_file(path, "w") as f:
        f.write(header)
        f.writelines(kept)


class Stopped(KeyboardInterrupt):
    """Raised once a stop asked for by a signal has left every checkpoint in order (and said so)."""


class StopRequest:
    """While active, SIGINT and SIGTERM set :attr:`requested` instead of killing the process.

    Training checks it after every episode. A second signal raises
    ``KeyboardInterrupt`` at once. Outside the main thread it does nothing.
    """

    def __init__(self, message: str | None = "stopping after this episode (again to stop at once) ..."):
        self.requested = False
        self.message = message
        self._saved: dict = {}

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        if self.message:
            print(self.message, file=sys.stderr, flush=True)

    def __enter__(self) -> StopRequest:
        with contextlib.suppress(ValueError):  # not the main thread
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._saved[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._saved.items():
            signal.signal(sig, handler)


def resume_learner(cls, checkpoint: Path, log: Path, env):
    """The learner saved at ``checkpoint`` (None if there is none yet), with ``log`` cut back to match it."""
    if not checkpoint.exists():
        trim_log(log, 0)
        return None
    learner = cls.load(checkpoint, env)
    trim_log(log, learner.episodes_done)
    return learner


def train_to(learner, episodes: int, *, checkpoint: Path, log: Path, checkpoint_every: int,
             should_stop: Callable[[], bool], progress: bool = False, tensorboard=None,
             on_checkpoint: Callable[[], None] | None = None) -> bool:
    """Train ``learner`` until it has ``episodes`` episodes, checkpointing on the way; True once it has.

    A checkpoint is written atomically every ``checkpoint_every`` episodes
    (0: only at the end), when ``should_stop()`` turns true (checked after
    every episode; training then stops there) and at the end. The log is
    appended to episode by episode. ``on_checkpoint`` runs after each write.
    """
    saved_at = [-1]

    def save() -> None:
        learner.save(checkpoint)
        saved_at[0] = learner.episodes_done
        if on_checkpoint is not None:
            on_checkpoint()

    def after_episode(_learner) -> bool:
        stop = should_stop()
        if stop or (checkpoint_every and learner.episodes_done % checkpoint_every == 0):
            save()
        return stop

    todo = episodes - learner.episodes_done
    if todo > 0:
        learner.learn(todo, log=log, progress=progress, tensorboard=tensorboard, callback=after_episode)
    if saved_at[0] != learner.episodes_done:
        save()
    return learner.episodes_done >= episodes


RUN_CONFIG_FIELDS = {
    "algo": (str, "a learner name such as q or dqn"),
    "case": (int, "one of the report's cases 1 to 5"),
    "episodes": (int, "the number of training episodes"),
    "seed": (int, "the run's seed"),
    "reward_closer": ((int, float), "a number"),
    "max_cycles": (int, "a number of cycles"),
    "observation": (str, "an observation mode such as paper"),
    "checkpoint": (str, "the checkpoint's file name, such as checkpoint.pt"),
    "config": (dict, "the learner's config"),
}
"""The entries of a run's ``config.json`` that loading the run needs, their types and what they are."""


def read_run_config(path: Path) -> dict:
    """The ``config.json`` that ``warehouse-rl train`` wrote at ``path``, or an error naming the file and
    what is wrong with it."""
    import json

    fix = "it is written by warehouse-rl train: train the run again (--force), or restore the file"
    try:
        saved = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise FileNotFoundError(f"{path.parent} holds no trained run ({path.name} missing); "
                                "give the --out folder of warehouse-rl train") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not a text file; {fix}") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON ({err.msg} at line {err.lineno}, column {err.colno}); "
                         f"{fix}") from None
    if not isinstance(saved, dict):
        raise ValueError(f"{path} holds a JSON {type(saved).__name__}, not the object of a run's settings; {fix}")
    for key, (kind, what) in RUN_CONFIG_FIELDS.items():
        if key not in saved:
            raise ValueError(f'{path} lacks the entry "{key}" ({what}); {fix}')
        value = saved[key]
        if isinstance(value, bool) or not isinstance(value, kind):
            raise ValueError(f'{path}: "{key}" must be {what}, got {value!r}; {fix}')
    name = saved["checkpoint"]
    if not name or Path(name).name != name:
        raise ValueError(f'{path}: "checkpoint" must be a file name in the run\'s folder, got {name!r}; {fix}')
    return saved
