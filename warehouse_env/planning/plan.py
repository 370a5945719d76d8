"""A plan and what the env says it achieves: :class:`Plan`, :func:`replay` through the AEC env, and
:func:`play_lifelong`, the lifelong planner's episode through a parallel env.

The planners search the core (:mod:`warehouse_env.core`); only :func:`replay`
and :func:`play_lifelong` play an env, the one the caller hands them, through
PettingZoo's public API.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from pettingzoo import AECEnv, ParallelEnv

from warehouse_env.core import Warehouse
from warehouse_env.planning.lifelong import LifelongPlanner, first_priorities

KINDS = ("optimal", "budget-exhausted", "feasible", "bound")
"""The labels a :class:`Plan` carries (see :attr:`Plan.kind`)."""

_OTHER_CONFIG = "; replay a plan on an env made from the config it was planned for"
"""The hint of :func:`replay`'s errors: the usual cause is a plan made for another config."""

@dataclass(frozen=True)
class Plan:
    """A plan (or a bound) and what the env says it achieves.

    For every kind but ``"bound"``, ``returns``, ``collisions``, ``delivered``
    and ``cycles`` are the env's metrics from :func:`replay` of ``actions``.
    """

    kind: str
    """``"optimal"``: proven optimal by exact search. ``"budget-exhausted"``:
    the exact search ran out of nodes; the best plan known, not proven optimal.
    ``"feasible"``: prioritised planning, achievable, no optimality claim.
    ``"bound"``: the sum of single-robot optima, an upper bound, not a plan."""
    optimal: bool
    """True only when the joint return is proven to be the best achievable."""
    total_return: float
    """The joint return: the sum of ``returns``."""
    returns: dict[str, float]
    """Each robot's return (for a bound: its single-robot optimum)."""
    actions: tuple[int, ...]
    """Actions in AEC turn order, skipping finished robots (empty for a bound)."""
    agents: tuple[str, ...]
    """The robot that takes each action (the same length as ``actions``)."""
    cycles: int
    """Cycles the episode lasts (for a bound: 0)."""
    delivered: dict[str, bool]
    """Whether each robot reaches its delivery point (for a bound: whether its
    single-robot optimum does)."""
    collisions: dict[str, int]
    """Blocked moves of each robot (for a bound: 0)."""
    bound: float
    """A proven upper bound on the optimal joint return (``total_return`` itself
    when ``optimal``)."""
    nodes: int = 0
    """Search nodes expanded to find it."""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown plan kind {self.kind!r}: choose one of {', '.join(KINDS)}")
        if len(self.actions) != len(self.agents):
            raise ValueError(f"{len(self.actions)} actions but {len(self.agents)} agents: give one robot per action")

    @property
    def success(self) -> bool:
        """Whether every robot delivers."""
        return all(self.delivered.values())


def replay(env, plan: Plan, *, record: bool = False) -> dict:
    """Run ``plan`` through ``env``'s public AEC API and return the env's metrics.

    ``env`` is a ``WarehouseEnv`` on the plan's config. Returns
    ``env.episode_summary()`` (returns, moves, collisions, delivered, success,
    cycles, makespan, sum_of_costs) plus ``total_return``; with ``record``,
    also ``frames``: ``env.render()`` at the start and after every cycle, and
    ``cycle_moves``: per cycle the plan's ``(agent, action)`` pairs played in
    it, grouped by the env's own cycle count.
    Raises ``ValueError`` when the plan does not fit the env (an action for
    the wrong robot, too few or too many actions).
    """
    if not isinstance(env, AECEnv) or not hasattr(env, "episode_summary"):
        raise TypeError(
            f"replay needs the AEC env (warehouse_env.env(config)), got {type(env).__name__}"
        )
    if env.config.random_maps is not None:
        raise ValueError("replay needs a fixed map: this env draws a new map at every reset (random_maps)")
    if plan.kind == "bound":
        raise ValueError(
            "this Plan is an upper bound (upper_bound), with no actions to replay; "
            "replay a plan from optimal_plan or feasible_plan"
        )
    env.reset()
    actions, agents = plan.actions, plan.agents
    frames = [env.render()] if record else None
    cycle_moves: list[list[tuple[str, int]]] = [[]]
    cycle, k = env.cycle, 0
    for agent in env.agent_iter():
        _, _, terminated, truncated, info = env.last()
        if terminated or truncated:
            action = None
        elif info["delivered"]:
            action = 0
        elif k == len(actions):
            raise ValueError(f"the plan has {len(actions)} actions but {agent} still acts after them{_OTHER_CONFIG}")
        elif agents[k] != agent:
            raise ValueError(
                f"action {k} of the plan is for {agents[k]} but the env asks {agent}: "
                f"the plan does not follow the turn order{_OTHER_CONFIG}"
            )
        else:
            action = actions[k]
            k += 1
            cycle_moves[-1].append((agent, action))
        env.step(action)
        if record and env.cycle != cycle:
            frames.append(env.render())
            cycle_moves.append([])
            cycle = env.cycle
    if k != len(actions):
        raise ValueError(f"the episode ended after {k} of the plan's {len(actions)} actions{_OTHER_CONFIG}")
    metrics = env.episode_summary()
    metrics["total_return"] = sum(metrics["returns"].values())
    if record:
        metrics["frames"] = frames
        metrics["cycle_moves"] = cycle_moves[:-1]
    return metrics


def core_replay(config, plan: Plan) -> dict:
    """Play ``plan`` in the core (:class:`~warehouse_env.core.Warehouse`, the rules the envs run) and return its
    :meth:`~warehouse_env.core.Warehouse.summary` plus ``total_return``: what :func:`replay` gives through the
    AEC env, whose every step is the core's ``play_turn`` (finished robots kept by ``fixed_agents`` take action 0)."""
    world = Warehouse(config.obstacle_mask(), config.spawns, config.goals,
                      rewards=(config.reward_move, config.reward_blocked, config.reward_delivered),
                      reward_closer=config.reward_closer, remove_finished=config.finished == "remove",
                      max_cycles=config.max_cycles, fixed_agents=config.fixed_agents)
    names, actions, k = config.agents, plan.actions, 0
    while world.order:
        i = world.agent
        if world.done[i]:
            world.play_turn(0)
            continue
        if k == len(actions) or plan.agents[k] != names[i]:
            raise ValueError(f"the plan does not fit its config at action {k} ({names[i]} is to move){_OTHER_CONFIG}")
        world.play_turn(actions[k])
        k += 1
    if k != len(actions):
        raise ValueError(f"the episode ended after {k} of the plan's {len(actions)} actions{_OTHER_CONFIG}")
    metrics = world.summary(names)
    metrics["total_return"] = sum(metrics["returns"].values())
    return metrics


def check_budget(max_nodes, default: int) -> int:
    budget = default if max_nodes is None else max_nodes
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ValueError(f"max_nodes must be a positive int or None, got {max_nodes!r}")
    return budget


def replayed(config, actions, agents, kind: str, *, bound: float | None, nodes: int) -> Plan:
    """A :class:`Plan` whose metrics are the env's, from :func:`replay`."""
    names = config.agents
    draft = Plan(
        kind=kind, optimal=kind == "optimal", total_return=math.nan, returns={},
        actions=tuple(actions), agents=tuple(names[i] for i in agents), cycles=0, delivered={},
        collisions={}, bound=math.nan, nodes=nodes,
    )
    metrics = core_replay(config, draft)
    total = metrics["total_return"]
    return dataclasses.replace(
        draft, total_return=total, returns=metrics["returns"], cycles=metrics["cycles"],
        delivered=metrics["delivered"], collisions=metrics["collisions"],
        bound=total if bound is None else bound,
    )


LIFELONG_POLICIES = ("pibt", "greedy")
"""What :func:`play_lifelong` plays: the lifelong planner, or its naive comparison."""


def play_lifelong(env, *, seed: int = 0, policy: str = "pibt") -> dict:
    """Play one lifelong episode through ``env`` and return its ``episode_summary()``.

    ``env`` is a parallel env (``warehouse_env.parallel_env(config)``) whose
    config has ``tasks="lifelong"`` and ``wait_action=True``; ``seed`` seeds
    its reset (its map, if ``random_maps``, and its draws of delivery points).
    ``policy`` ``"pibt"``: :meth:`LifelongPlanner.plan` every cycle, priorities
    from :func:`first_priorities`; ``"greedy"``: :meth:`LifelongPlanner.greedy`
    (never waits, blocked where a robot is in the way). The figures,
    throughput included, are the env's own.
    """
    if not isinstance(env, ParallelEnv) or not hasattr(env, "episode_summary"):
        raise TypeError(f"play_lifelong needs the parallel env (warehouse_env.parallel_env(config)), "
                        f"got {type(env).__name__}")
    config = env.config
    if config.tasks != "lifelong" or not config.wait_action:
        raise ValueError(
            f"play_lifelong needs tasks='lifelong' and wait_action=True (got tasks={config.tasks!r}, "
            f"wait_action={config.wait_action}): the planner gives robots new delivery points and lets them wait"
        )
    if policy not in LIFELONG_POLICIES:
        raise ValueError(f"unknown policy {policy!r}: choose one of {', '.join(LIFELONG_POLICIES)}")
    env.reset(seed=seed)
    world, names = env.world, env.possible_agents
    planner = LifelongPlanner(world.layout.obstacles)
    priorities = first_priorities(len(names))
    while env.agents:
        if policy == "pibt":
            actions, priorities = planner.plan(world.positions, world.goals, priorities)
        else:
            actions = planner.greedy(world.positions, world.goals)
        env.step(dict(zip(names, actions)))
    return env.episode_summary()
