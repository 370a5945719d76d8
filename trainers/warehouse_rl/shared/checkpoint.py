"""The shared-policy checkpoint file: one zip of ``meta.json`` and SB3's own model file.

``meta.json`` holds the format name, the algorithm, the seed, the training
counters, the learner's config and the warehouse config; ``sb3_model.zip`` is
what SB3's ``model.save`` writes (policy and optimiser state). The learners'
``save`` and ``load`` (:class:`~warehouse_rl.shared.base.SharedPolicyLearner`) build on
:func:`write_checkpoint` and :func:`read_checkpoint`.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

from warehouse_rl.algorithms.checkpoints import UNREADABLE, CheckpointError
from warehouse_rl.files import atomic_file

CHECKPOINT_FORMAT = "warehouse-rl-shared-policy"
"""The ``format`` entry of a shared-policy checkpoint's ``meta.json``."""


def write_checkpoint(path: str | Path, meta: dict, model) -> None:
    """Write ``meta`` (with the format name added) and the SB3 ``model`` to ``path``, atomically."""
    buffer = io.BytesIO()
    model.save(buffer, exclude=["replay_buffer", "lr_schedule", "learning_rate"])
    with atomic_file(path) as f, zipfile.ZipFile(f, "w") as archive:
        archive.writestr("meta.json", json.dumps({"format": CHECKPOINT_FORMAT, **_jsonable(meta)}, indent=1))
        archive.writestr("sb3_model.zip", buffer.getvalue())


def read_checkpoint(path: Path, algorithm: str, reader: str) -> tuple[dict, dict]:
    """``(meta, params)`` of the file at ``path`` written by :func:`write_checkpoint` for ``algorithm``.

    ``params`` is SB3's parameter dict (policy and optimiser state). A file of
    another format or algorithm, or one that cannot be read, raises
    :class:`~warehouse_rl.algorithms.checkpoints.CheckpointError` saying so; ``reader``
    names the class whose ``save`` writes such files.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            meta = json.loads(archive.read("meta.json"))
            model_bytes = archive.read("sb3_model.zip")
        if meta.get("format") != CHECKPOINT_FORMAT or meta.get("algorithm") != algorithm:
            raise CheckpointError(
                f"{path} is not a {algorithm} checkpoint (found format={meta.get('format')!r}, "
                f"algorithm={meta.get('algorithm')!r}); use the learner class that wrote it"
            )
        return meta, _sb3_params(model_bytes)
    except CheckpointError:
        raise
    except (*UNREADABLE, AttributeError) as err:
        raise unreadable(path, reader, err) from None


def unreadable(path: Path, reader: str, err: BaseException) -> CheckpointError:
    """The error for a checkpoint that is damaged, truncated or not written by ``reader``'s ``save``."""
    return CheckpointError(
        f"{path} is not a readable shared-policy checkpoint: it is damaged or truncated, or was not "
        f"written by {reader}.save ({type(err).__name__}); train again, or give another checkpoint"
    )


def _sb3_params(model_bytes: bytes) -> dict:
    """The parameter dict (policy and optimiser state) of an SB3 model file."""
    from stable_baselines3.common.save_util import load_from_zip_file

    _, params, _ = load_from_zip_file(io.BytesIO(model_bytes), device="cpu")
    return params


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_jsonable(v) for v in value]
    return value
