"""What every trainer shares: per-agent episode metrics from the AEC loop, and the episode log.

The independent trainers, and every trainer's evaluation, talk to an
environment only through the PettingZoo AEC API (``agent_iter``, ``last``,
``step``), or for a parallel evaluation its parallel API (``reset``,
``step``); the shared-policy learners train on the batch simulator and log
the same columns. Metrics come from what that API gives:
the return is the sum of the rewards ``last()`` reports, moves are the
non-None actions taken, ``truncated`` is the final truncation flag,
``delivered`` the robot's deliveries (``info["deliveries"]``, where the env
provides it: 0 or 1 for one-shot tasks, the count under lifelong tasks; else
the final termination flag), and collisions are read from
``info["collisions"]`` where the env provides it (ours does; NaN elsewhere).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

COLUMNS = ("episode", "agent", "return", "moves", "collisions", "delivered", "truncated")
"""Columns of ``episodes.csv``: one row per episode and agent."""


@dataclass
class AgentEpisode:
    """One agent's metrics over one episode."""

    agent: str
    ret: float = 0.0
    moves: int = 0
    collisions: float = math.nan
    delivered: int = 0
    """Deliveries: 0 or 1 in a one-shot episode, the count in a lifelong one."""
    truncated: bool = False

    def row(self, episode: int) -> dict:
        return {
            "episode": episode,
            "agent": self.agent,
            "return": round(self.ret, 6),
            "moves": self.moves,
            "collisions": self.collisions,
            "delivered": int(self.delivered),
            "truncated": int(self.truncated),
        }


class EpisodeStats:
    """Per-agent metrics of one AEC episode, fed from the ``agent_iter`` loop.

    Call :meth:`observed` with what ``last()`` returned and :meth:`acted` after
    each non-None action.
    """

    def __init__(self, agents: Iterable[str]):
        self.agents = {a: AgentEpisode(a) for a in agents}

    def observed(self, agent: str, reward: float, termination: bool, truncation: bool, info: dict) -> None:
        record = self.agents[agent]
        record.ret += float(reward)
        if "collisions" in info:
            record.collisions = info["collisions"]
        record.delivered = int(info["deliveries"]) if "deliveries" in info else int(termination)
        record.truncated = bool(truncation)

    def acted(self, agent: str) -> None:
        self.agents[agent].moves += 1

    def rows(self, episode: int) -> list[dict]:
        return [record.row(episode) for record in self.agents.values()]


def play_episode(env, choose: Callable[[str, object, dict], int], seed: int | None = None) -> EpisodeStats:
    """Run one AEC episode with ``choose(agent, observation, info) -> action``."""
    env.reset(seed=seed)
    stats = EpisodeStats(env.possible_agents)
    for agent in env.agent_iter():
        obs, reward, termination, truncation, info = env.last()
        stats.observed(agent, reward, termination, truncation, info)
        if termination or truncation:
            action = None
        else:
            action = choose(agent, obs, info)
            stats.acted(agent)
        env.step(action)
    return stats


def play_parallel_episode(env, choose: Callable[[dict], dict], seed: int | None = None) -> EpisodeStats:
    """Run one episode of a parallel env with ``choose({agent: observation}) -> {agent: action}`` per cycle.

    ``choose`` gets the observations of the robots in ``env.agents``; the
    metrics are those of :func:`play_episode` (a move is an action given to a
    live robot).
    """
    observations, infos = env.reset(seed=seed)
    stats = EpisodeStats(env.possible_agents)
    for agent in env.agents:
        stats.observed(agent, 0.0, False, False, infos[agent])
    while env.agents:
        actions = choose({agent: observations[agent] for agent in env.agents})
        for agent in actions:
            stats.acted(agent)
        observations, rewards, terminations, truncations, infos = env.step(actions)
        for agent, reward in rewards.items():
            stats.observed(agent, reward, terminations[agent], truncations[agent], infos[agent])
    return stats


class EpisodeLog:
    """Writes ``episodes.csv`` (columns :data:`COLUMNS`), one row per episode and agent.

    Opens with ``append=True`` to continue a log after loading a checkpoint.
    """

    def __init__(self, path: str | Path, *, append: bool = False):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        exists = append and self.path.exists() and self.path.stat().st_size > 0
        self._file = self.path.open("a" if exists else "w", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=COLUMNS)
        if not exists:
            self._writer.writeheader()

    def write(self, rows: Iterable[dict]) -> None:
        self._writer.writerows(rows)
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> EpisodeLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_log(path: str | Path) -> list[dict]:
    """Read an ``episodes.csv`` back, with numeric columns parsed."""
    with Path(path).open(newline="") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        row["episode"] = int(row["episode"])
        row["return"] = float(row["return"])
        row["moves"] = int(row["moves"])
        row["collisions"] = float(row["collisions"]) if row["collisions"] not in ("", "nan") else math.nan
        row["delivered"] = int(row["delivered"])
        row["truncated"] = int(row["truncated"])
    return rows


def write_log(path: str | Path, rows: Iterable[dict]) -> None:
    """Write a whole ``episodes.csv`` at once, atomically (see :func:`warehouse_rl.files.atomic_file`)."""
    from warehouse_rl.files import atomic_file

    with atomic_file(path, "w") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)


def require(*modules: str) -> None:
    """A ``ModuleNotFoundError`` naming the first of ``modules`` that is not installed, before any work."""
    import importlib.util

    for name in modules:
        if importlib.util.find_spec(name) is None:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)


def tensorboard_writer_class():
    """torch's TensorBoard ``SummaryWriter``, or an ImportError that says what to install."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as err:
        raise ImportError(
            "TensorBoard logging needs torch and the tensorboard package: pip install tensorboard "
            f"(or leave tensorboard=None); import failed with: {err}"
        ) from err
    return SummaryWriter


def tensorboard_writer(directory: str | Path | None):
    """A TensorBoard ``SummaryWriter`` for ``directory``, or None."""
    if directory is None:
        return None
    return tensorboard_writer_class()(str(directory))
