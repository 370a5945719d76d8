"""Planners on the env's own rules: the exact optimum, a fast bound and a fast feasible plan.

Every planner searches over the core's states with the core's own rules:
each move's successor and reward come from
:meth:`warehouse_env.core.Layout.outcome` (nothing is moved and moved back),
the robot to move next from :func:`warehouse_env.core.next_mover`. The turn
structure is the env's: robots act in the order robot_0, robot_1, ...; a
robot that delivered acts no more; every other robot moves every cycle (there
is no wait action, so waiting is a bounce or a deliberate blocked move); the
episode is truncated after ``max_cycles`` cycles.

The objective is the joint return, the sum of the robots' returns under the
configured rewards (``reward_closer`` shaping included). Three planners:

The package: :mod:`~warehouse_env.planning.search` (exact A* over joint
states), :mod:`~warehouse_env.planning.prioritised` (prioritised planning),
:mod:`~warehouse_env.planning.problem` (costs, distances, the heuristic's
parts), :mod:`~warehouse_env.planning.plan` (:class:`Plan`, :func:`replay`)
and :mod:`~warehouse_env.planning.planners` (the three functions below);
:mod:`~warehouse_env.planning.lifelong` (the lifelong baseline, last below).

* :func:`optimal_plan`: A* over joint states (robot cells, delivered flags,
  whose turn it is), one robot's move per edge, so the branching factor is 4.
  Its answer is proven optimal, or labelled ``"budget-exhausted"`` when the
  node budget runs out first (then the best plan known is returned, with a
  proven upper bound on the optimum).
* :func:`upper_bound`: the sum of the single-robot optima (each robot alone on
  the map), an upper bound on the joint return; no plan.
* :func:`feasible_plan`: prioritised planning over space-time, adapted to
  turn-by-turn moves: achievable (replayed through the env), no optimality claim.

Every plan's returns come from :func:`replay`, which runs the plan through the
env's public AEC API: the planners' claims are checked by the env, not assumed.

For lifelong tasks (``tasks="lifelong"``, ``wait_action=True``), where what
counts is throughput, :mod:`~warehouse_env.planning.lifelong` has a fast
decentralised baseline: :class:`LifelongPlanner`, PIBT adapted to the
sequential moves (none of its moves is blocked), one cycle at a time from the
robots' cells, delivery points and priorities (:func:`first_priorities`);
:func:`play_lifelong` plays it through the parallel env and returns the env's
``episode_summary()``, throughput included.

Search details. Each move's reward comes from ``Layout.outcome``. The search
minimises a non-negative cost: ``-reward`` for a move or a blocked move, and
``-reward_move`` for the delivering move, whose extra ``reward_delivered -
reward_move`` is paid back as a bonus; a robot still undelivered at truncation
forgoes that bonus. Shaping (``reward_closer``) is potential-based, so it adds
``reward_closer * (d_spawn - d_final)`` per robot and enters only at
truncation. The heuristic gives each undelivered robot the cheapest cost it
could still pay alone: ``d`` moves, ``d`` its shortest distance to its delivery
point with parked robots counted as walls (it is consistent). A plan that
reaches the horizon costs at least ``max_cycles`` moves, so the search first
ignores time below that cost, and searches over (state, cycle) only when no
plan that delivers every robot is cheaper.
"""

from warehouse_env.planning.lifelong import LifelongPlanner, first_priorities
from warehouse_env.planning.plan import KINDS, LIFELONG_POLICIES, Plan, play_lifelong, replay
from warehouse_env.planning.planners import (
    DEFAULT_MAX_NODES,
    FEASIBLE_MAX_NODES,
    GREEDY_WEIGHT,
    feasible_plan,
    optimal_plan,
    upper_bound,
)

__all__ = [
    "DEFAULT_MAX_NODES", "FEASIBLE_MAX_NODES", "GREEDY_WEIGHT", "KINDS", "LIFELONG_POLICIES",
    "LifelongPlanner", "Plan", "feasible_plan", "first_priorities", "optimal_plan", "play_lifelong", "replay",
    "upper_bound",
]
