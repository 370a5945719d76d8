"""What every checkpoint of the independent learners shares: its format tag, its errors, its path check."""

from __future__ import annotations

import pickle
import struct
import zipfile
import zlib
from pathlib import Path

CHECKPOINT_FORMAT = "warehouse-rl-checkpoint"
"""The ``format`` entry of every checkpoint this package writes."""


class CheckpointError(ValueError):
    """A checkpoint file that cannot be loaded: the message names the file and what is wrong."""


UNREADABLE = (OSError, ValueError, KeyError, TypeError, IndexError, EOFError, RuntimeError,
              zipfile.BadZipFile, zlib.error, struct.error, pickle.UnpicklingError)
"""What reading a damaged or foreign checkpoint can raise (numpy, zipfile, zlib, json, torch)."""


def check_checkpoint_path(path: str | Path) -> Path:
    """The checkpoint path, or a clear error when there is no such file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}: give the path a learner's save() wrote")
    return path
