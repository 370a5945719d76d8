"""How every learner acts: ``predict`` on all robots' observations at once, ``act`` for one, and evaluation.

``learner.predict(observations, deterministic=True)`` takes the observations
of several robots in one call and returns ``(actions, None)``, as
Stable-Baselines3's ``predict`` does (the ``None`` stands for the recurrent
state, which no learner here has). The observations come in one of two forms,
and the actions go back in the same form:

* a dict ``{agent: observation}``, what the parallel env's ``reset`` and
  ``step`` give (any of the robots, such as those still in ``env.agents``):
  the actions are a dict ``{agent: action}`` with the same keys in the same
  order;
* an array ``(n_robots, *observation_shape)``, row ``i`` the observation of
  robot ``i`` of ``possible_agents``: the actions are an int64 array
  ``(n_robots,)``.

``learner.act(agent, observation)`` is one robot's action: the action
``predict`` gives that robot in any batch (the tests check it, exactly). Evaluation plays the AEC env with ``act`` (each robot, in its
turn, sees the moves made before it in the cycle), or the parallel env with
one ``predict`` per cycle (every robot decides from the cycle's first
observation, so the episodes can differ): :func:`evaluate_policy`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import numpy as np

from warehouse_rl.common import play_episode, play_parallel_episode


@dataclasses.dataclass(frozen=True)
class ObservationBatch:
    """The observations handed to ``predict``, checked: which robots, in what order, and in which form."""

    agents: list[str]
    """The robots, in the order given (the array form: the learner's agents; only a dict's are read)."""
    index: np.ndarray
    """intp: each robot's position in the learner's ``agents`` (where any robot goes: its position in the batch)."""
    observations: Sequence
    """One observation per robot: a list (from a dict) or the array's rows."""
    keyed: bool
    """Whether they came as a dict (the actions then go back as one)."""

    def actions(self, actions: np.ndarray):
        """``actions`` (int64, one per robot) in the form the observations came in."""
        return dict(zip(self.agents, actions.tolist())) if self.keyed else actions


def read_batch(observations, agents: list[str], shapes: Sequence[tuple | None], *,
               any_agent: bool = False) -> ObservationBatch:
    """Check ``predict``'s observations: a dict ``{agent: obs}`` or an array ``(len(agents), *shape)``.

    ``shapes``: each agent's observation shape (None where its space has
    none; its observations are then not checked, and the array form needs a
    dict instead). ``any_agent``: a policy that acts for any robot (the
    shared policy): a dict may name robots beyond ``agents`` and an array
    may have any number of rows, all of shape ``shapes[0]``.
    """
    if isinstance(observations, (dict, Mapping)):  # dict first: the common case, checked fastest
        names, values = list(observations), list(observations.values())
        position = {name: j for j, name in enumerate(names)} if any_agent else {a: i for i, a in enumerate(agents)}
        unknown = [name for name in names if name not in position]
        if unknown:
            raise unknown_agents(unknown, agents)
        for name, value in zip(names, values):
            check_observation(name, value, shapes[0 if any_agent else position[name]])
        return ObservationBatch(names, np.array([position[name] for name in names], dtype=np.intp), values, True)
    if shapes[0] is None or any(shape != shapes[0] for shape in shapes):
        raise ValueError("the robots' observations have no common shape to stack: pass a dict {agent: observation}")
    array = np.asarray(observations)
    rows = array.shape[0] if any_agent and array.ndim == len(shapes[0]) + 1 else len(agents)
    if array.shape != (rows, *shapes[0]):
        expected = f"(robots, {', '.join(map(str, shapes[0]))})" if any_agent else str((rows, *shapes[0]))
        raise ValueError(f"expected observations of shape {expected} (one row per robot"
                         f"{'' if any_agent else ' of possible_agents'}), got {array.shape}; "
                         "or pass a dict {agent: observation}")
    return ObservationBatch(list(agents), np.arange(rows, dtype=np.intp), array, False)


def unknown_agents(names: list, agents: list[str]) -> KeyError:
    """The error of ``predict`` and ``act`` for robots the learner does not have."""
    return KeyError(f"unknown agent(s) {names}; the agents are {agents}")


def check_observation(name: str, value, shape: tuple | None) -> None:
    """A one-line ValueError unless ``value`` has ``shape`` (None: any)."""
    got = value.shape if isinstance(value, np.ndarray) else np.shape(value)
    if shape is not None and got != shape:
        raise ValueError(f"{name}: expected an observation of shape {shape}, got {got}")


def evaluate_policy(learner, env, episodes: int, seed: int | None = None, *, deterministic: bool = True) -> list[dict]:
    """Episodes of ``learner`` on ``env``, no learning; one row per robot per episode (``warehouse_rl.common.COLUMNS``).

    An AEC env is played turn by turn, each robot's action from
    ``learner.act`` on the observation of its turn; a parallel env cycle by
    cycle, the actions of all live robots from one ``learner.predict``.
    ``seed`` seeds the first episode (None: the env's stream goes on).
    ``deterministic``: greedy actions, or actions drawn from the policy where
    the learner has one.
    """
    rows = []
    for episode in range(episodes):
        first = seed if episode == 0 else None
        if hasattr(env, "agent_iter"):
            stats = play_episode(env, lambda agent, obs, info: learner.act(agent, obs, deterministic=deterministic),
                                 seed=first)
        else:
            stats = play_parallel_episode(env, lambda obs: learner.predict(obs, deterministic=deterministic)[0],
                                          seed=first)
        rows.extend(stats.rows(episode))
    return rows


def parallel_twin(env):
    """A parallel env of the warehouse that the AEC ``env`` simulates (the same config, no rendering)."""
    import warehouse_env
    from warehouse_env.config import WarehouseConfig

    config = getattr(env.unwrapped, "config", None)
    if not isinstance(config, WarehouseConfig):
        raise ValueError("a parallel evaluation plays the warehouse's parallel env: it needs a warehouse env "
                         f"(warehouse_env.env(...)), got {type(env.unwrapped).__name__}")
    return warehouse_env.parallel_env(dataclasses.replace(config, render_mode=None))
