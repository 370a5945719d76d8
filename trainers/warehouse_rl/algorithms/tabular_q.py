"""Independent tabular Q-learning (the report's Algorithm 1): one Q-table per agent.

Each agent's table maps its observation (the bytes of the observation array)
to one value per action. A state is added when the agent first meets it,
with values drawn as ``init`` says (the report: random values). After each
completed transition ``(s, a, r, s')`` of an agent (see
``warehouse_rl.algorithms.independent``):

    Q(s, a) += alpha * (r + gamma * max_a' Q(s', a') - Q(s, a))

with the bootstrap term left out when ``s'`` is terminal. Actions are
epsilon-greedy; greedy ties go to the lowest action index.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from warehouse_env.validation import setting
from warehouse_rl.algorithms.checkpoints import (
    UNREADABLE,
    CheckpointError,
    check_checkpoint_path,
    common_state,
    from_common_state,
)
from warehouse_rl.algorithms.independent import IndependentLearner, LearnerConfig
from warehouse_rl.files import atomic_file


@dataclass(frozen=True, kw_only=True)
class QConfig(LearnerConfig):
    """Independent Q-learning: Table II's parameters (inherited) and the table's initial values."""

    init: Literal["random", "zeros", "optimistic"] = setting("random", """Values of a newly met state:
        ``"random"`` (the report's "random values"), uniform in ``[init_low, init_high)``; ``"zeros"``;
        ``"optimistic"``, all ``init_value``.""")
    init_low: float = setting(0.0, "Lower bound of the random initial values (our choice; the report gives none).",
                              low=-1e9, high=1e9)
    init_high: float = setting(1.0, "Upper bound of the random initial values (our choice; the report gives "
                               "none).", low=-1e9, high=1e9)
    init_value: float = setting(10.0, """The value of every action in a new state under ``init="optimistic"``
        (10: the delivery reward, an upper bound of any return in the warehouse).""", low=-1e9, high=1e9)

    def __post_init__(self):
        super().__post_init__()
        if self.init_low >= self.init_high:
            raise ValueError(f"init_low={self.init_low} must be below init_high={self.init_high}")


class QLearner(IndependentLearner):
    """Independent tabular Q-learning on any PettingZoo AEC env with discrete actions.

    ``QLearner(env, config=QConfig(), seed=0)``; then ``learn``, ``predict``,
    ``evaluate``, ``save`` and ``QLearner.load(path, env)``.
    """

    Config = QConfig
    algorithm = "q"
    checkpoint_suffix = ".npz"
    _box_only = False

    def __init__(self, env, config: QConfig | None = None, *, seed: int = 0):
        super().__init__(env, config, seed=seed)
        self.tables: list[dict[bytes, np.ndarray]] = [{} for _ in self.agents]
        """Per agent: observation bytes -> float64 values, one per action."""

    @staticmethod
    def key(observation) -> bytes:
        """The Q-table key of an observation: the bytes of the array."""
        return np.asarray(observation).tobytes()

    def _row(self, i: int, observation) -> np.ndarray:
        """Agent ``i``'s values for ``observation``, adding the state on first sight."""
        table = self.tables[i]
        k = self.key(observation)
        row = table.get(k)
        if row is None:
            config, n = self.config, self.n_actions[i]
            if config.init == "random":
                row = self._rngs[i].uniform(config.init_low, config.init_high, n)
            elif config.init == "zeros":
                row = np.zeros(n)
            else:
                row = np.full(n, config.init_value)
            table[k] = row
        return row

    def _greedy(self, i: int, observation, rng: np.random.Generator) -> int:
        row = self.tables[i].get(self.key(observation))
        if row is None:
            return int(rng.integers(self.n_actions[i]))
        return int(np.argmax(row))

    def _greedy_batch(self, batch) -> np.ndarray:
        """Each robot's row looked up by its observation's bytes, argmax per row; an unseen state draws from
        the evaluation generator, robot by robot in the batch's order (as :meth:`_greedy` does one at a time)."""
        key, tables, rng, n_actions = self.key, self.tables, self._eval_rng, self.n_actions
        rows = [tables[i].get(key(obs)) for i, obs in zip(batch.index, batch.observations)]
        return np.array([rng.integers(n_actions[i]) if row is None else row.argmax()
                         for i, row in zip(batch.index, rows)], dtype=np.int64)

    def _explore(self, i: int, observation) -> int:
        self._row(i, observation)
        return super()._explore(i, observation)

    def _transition(self, i, obs, action, reward, next_obs, terminal) -> None:
        row = self._row(i, obs)
        target = reward if terminal else reward + self.config.gamma * float(self._row(i, next_obs).max())
        row[action] += self.config.alpha * (target - row[action])

    def states_seen(self) -> list[int]:
        """Number of states in each agent's table."""
        return [len(t) for t in self.tables]

    # ------------------------------------------------------------- checkpoint
    def save(self, path: str | Path) -> None:
        """Write a ``.npz`` checkpoint (atomically): tables, epsilons, counters, generator states, config."""
        arrays = {"meta": np.array(json.dumps(common_state(self)))}
        for i, table in enumerate(self.tables):
            keys = list(table)
            width = len(keys[0]) if keys else 0
            arrays[f"keys_{i}"] = np.frombuffer(b"".join(keys), dtype=np.uint8).reshape(len(keys), width)
            arrays[f"values_{i}"] = np.array(list(table.values())).reshape(len(keys), self.n_actions[i])
        with atomic_file(path) as f:
            np.savez_compressed(f, **arrays)

    @classmethod
    def load(cls, path: str | Path, env) -> QLearner:
        """Load a checkpoint written by :meth:`save` to continue training or to evaluate on ``env``."""
        path = check_checkpoint_path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
            state = json.loads(str(arrays["meta"]))
            learner = from_common_state(cls, state, env, path)
            for i in range(len(learner.agents)):
                keys, values = arrays[f"keys_{i}"], arrays[f"values_{i}"]
                learner.tables[i] = {k.tobytes(): v.copy() for k, v in zip(keys, values)}
        except CheckpointError:
            raise
        except (*UNREADABLE, AttributeError) as err:
            raise CheckpointError(
                f"{path} is not a readable Q-learning checkpoint: it is damaged or truncated, or was not "
                f"written by QLearner.save ({type(err).__name__}); train again, or give another checkpoint"
            ) from None
        return learner
