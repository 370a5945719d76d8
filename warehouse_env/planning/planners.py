"""The three planners: the exact optimum, the sum-of-single-robot-optima bound, a fast feasible plan."""

from __future__ import annotations

import dataclasses

from warehouse_env.config import WarehouseConfig
from warehouse_env.planning.plan import Plan, check_budget, replayed
from warehouse_env.planning.prioritised import interleave, prioritized, priority_orders
from warehouse_env.planning.problem import Problem
from warehouse_env.planning.search import search

DEFAULT_MAX_NODES = 500_000
"""Default node budget of :func:`optimal_plan` (expansions): about 0.35 GB and 10-20 CPU
seconds at the rates ``benchmarks/planning_speed.py`` measures (see docs/planning.md)."""

FEASIBLE_MAX_NODES = 100_000
"""Default node budget of the weighted A* in :func:`feasible_plan`."""

GREEDY_WEIGHT = 5
"""Heuristic weight of the weighted A* that :func:`feasible_plan` falls back on."""


def optimal_plan(config: WarehouseConfig, *, max_nodes: int | None = None) -> Plan:
    """The plan with the best joint return, by A* over joint states.

    ``max_nodes`` caps the expansions (default :data:`DEFAULT_MAX_NODES`).
    Within the budget the answer is proven optimal (``optimal=True``, kind
    ``"optimal"``); otherwise it is the plan of :func:`feasible_plan`, kind
    ``"budget-exhausted"``, with ``bound`` the tighter of the search's proven
    bound and :func:`upper_bound` (or kind ``"optimal"`` after all, when that
    plan reaches the bound). A map on which no plan delivers every robot
    (say two robots that must swap places in a corridor) gets its true optimum,
    truncated at ``max_cycles``, with ``success`` False.
    """
    budget = check_budget(max_nodes, DEFAULT_MAX_NODES)
    problem = Problem(config)
    found = search(problem, budget)
    if found.actions is not None:
        plan = replayed(config, found.actions, found.agents, "optimal", bound=None, nodes=found.nodes)
        problem.check_claim(plan, found.objective)
        return plan
    bound = min(problem.to_return(found.lower), upper_bound(config).total_return)
    try:
        best = feasible_plan(config)
    except ValueError as err:
        raise ValueError(f"the exact search found no proof within {budget} nodes, and {err}") from None
    if best.total_return >= bound - 1e-9 * max(1.0, abs(bound)):
        return dataclasses.replace(best, kind="optimal", optimal=True, bound=best.total_return, nodes=found.nodes)
    return dataclasses.replace(best, kind="budget-exhausted", bound=bound, nodes=found.nodes)


def upper_bound(config: WarehouseConfig) -> Plan:
    """The sum of single-robot optima: no joint plan returns more (kind ``"bound"``).

    A robot alone with shortest path d (within ``max_cycles``) returns at best
    ``reward_delivered + (d - 1) * reward_move`` (plus its shaping); other
    robots can only block it or lengthen its path.
    """
    problem = Problem(config)
    returns, delivered = {}, {}
    for j, name in enumerate(config.agents):
        value, delivers = problem.single_robot_optimum(j)
        returns[name] = value
        delivered[name] = delivers
    total = sum(returns.values())
    return Plan(
        kind="bound", optimal=False, total_return=total, returns=returns, actions=(), agents=(),
        cycles=0, delivered=delivered, collisions=dict.fromkeys(config.agents, 0), bound=total,
    )


def feasible_plan(config: WarehouseConfig, *, max_nodes: int | None = None) -> Plan:
    """A good achievable plan, fast (kind ``"feasible"``, no optimality claim).

    Prioritised planning: robots are planned one at a time in a priority
    order, each by A* over (cycle, cell) against the planned robots' fixed
    moves, never standing where a planned robot is about to move nor parking
    on its path. Every priority order is tried when there are at most 24, else
    four (turn order, its reverse, longest and shortest trip first). When no
    order delivers every robot (a head-on meeting in a corridor defeats every
    order), weighted A* over joint states (heuristic times
    :data:`GREEDY_WEIGHT`, at most ``max_nodes`` expansions, default
    :data:`FEASIBLE_MAX_NODES`) tries too. The plan whose search cost promises
    the best return wins, and its replay through the env must give that return
    (``RuntimeError`` otherwise); raises ``ValueError`` when neither finds any plan.
    """
    budget = check_budget(max_nodes, FEASIBLE_MAX_NODES)
    problem = Problem(config)
    bound = upper_bound(config).total_return
    candidates, nodes, success = [], 0, False
    for order in priority_orders(problem):
        moves, objective, expanded = prioritized(problem, order)
        nodes += expanded
        if moves is not None:
            actions, agents = interleave(problem, moves)
            candidates.append((actions, agents, objective))
            success = success or all(delivered for _, _, delivered in moves.values())
    if not success:
        found = search(problem, budget, weight=GREEDY_WEIGHT)
        nodes += found.nodes
        if found.actions is not None:
            candidates.append((found.actions, found.agents, found.objective))
    if not candidates:
        raise ValueError(
            "no feasible plan: prioritised planning failed in every priority order and weighted "
            f"A* found none in {budget} nodes; raise max_nodes"
        )
    actions, agents, objective = min(candidates, key=lambda candidate: candidate[2])
    plan = replayed(config, actions, agents, "feasible", bound=bound, nodes=nodes)
    problem.check_claim(plan, objective)
    return plan
