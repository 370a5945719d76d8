"""What every checkpoint of the independent learners shares: its format tag, its errors, its path check,
and the learner's state besides its models (config, seed, counters, epsilons, its generators).

The env's state is not in it: a loaded learner replays the env's resets from
its seed before training on (``warehouse_rl.algorithms.independent``).
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np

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


def common_state(learner) -> dict:
    """Everything of an independent learner but its models: config, seed, counters, epsilons, generator states."""
    return {
        "format": CHECKPOINT_FORMAT,
        "algorithm": learner.algorithm,
        "agents": list(learner.agents),
        "config": json.dumps(dataclasses.asdict(learner.config)),
        "seed": learner.seed,
        "episodes_done": learner.episodes_done,
        "epsilon": learner.epsilon.tolist(),
        "steps": learner.steps.tolist(),
        "rng": json.dumps([r.bit_generator.state for r in learner._rngs]),
    }


def from_common_state(cls, state: dict, env, path: Path):
    """A learner of class ``cls`` (models not yet loaded) rebuilt from :func:`common_state`, checked to fit ``env``."""
    if state.get("format") != CHECKPOINT_FORMAT or state.get("algorithm") != cls.algorithm:
        raise CheckpointError(
            f"{path} is not a {cls.algorithm} checkpoint of warehouse-rl (found format="
            f"{state.get('format')!r}, algorithm={state.get('algorithm')!r}); use the learner "
            "class that wrote it (warehouse_rl.experiments.registry.ALGORITHMS)"
        )
    config = cls.Config(**json.loads(state["config"]))
    learner = cls(env, config, seed=int(state["seed"]))
    if list(state["agents"]) != learner.agents:
        raise CheckpointError(
            f"{path} was trained on agents {list(state['agents'])}, but the env has "
            f"{learner.agents}; load it with the env it was trained on"
        )
    learner.episodes_done = int(state["episodes_done"])
    learner.epsilon[:] = np.asarray(state["epsilon"], dtype=np.float64)
    learner.steps[:] = np.asarray(state["steps"], dtype=np.int64)
    for rng, rng_state in zip(learner._rngs, json.loads(state["rng"])):
        rng.bit_generator.state = rng_state
    return learner
