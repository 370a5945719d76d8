"""Planners on the env's own rules: the exact optimum, a fast bound and a fast feasible plan.

Every planner here drives :class:`warehouse_env.core.Warehouse` through its
``move`` / ``restore`` methods, so the rules of a move exist once, in the core.
What the planners add is the turn structure of the AEC env: robots act in the
order robot_0, robot_1, ...; a robot that delivered acts no more; every other
robot moves every cycle (there is no wait action, so waiting is a bounce or a
deliberate blocked move); the episode is truncated after ``max_cycles`` cycles.

The objective is the joint return, the sum of the robots' returns under the
configured rewards (``reward_closer`` shaping included). Three planners:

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

Search details. Each move's reward comes from ``Warehouse.move``. The search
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

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math
from bisect import bisect_right
from collections import defaultdict
from dataclasses import dataclass

from warehouse_env.config import WarehouseConfig
from warehouse_env.core import DELIVERED, DELTAS, MOVED, N_ACTIONS, Warehouse, shortest_distances
from warehouse_env.env import WarehouseEnv

DEFAULT_MAX_NODES = 500_000
"""Default node budget of :func:`optimal_plan` (expansions): about 0.35 GB and 10-20 CPU
seconds at the rates ``benchmarks/planning_speed.py`` measures (see docs/planning.md)."""

FEASIBLE_MAX_NODES = 100_000
"""Default node budget of the weighted A* in :func:`feasible_plan`."""

KINDS = ("optimal", "budget-exhausted", "feasible", "bound")
"""The labels a :class:`Plan` carries (see :attr:`Plan.kind`)."""

GREEDY_WEIGHT = 5
"""Heuristic weight of the weighted A* that :func:`feasible_plan` falls back on."""

_REVERSE = tuple(DELTAS.index((-dr, -dc)) for dr, dc in DELTAS)
"""The action that undoes each action's move (the search steps back instead of restoring)."""

_OTHER_CONFIG = "; replay a plan on an env made from the config it was planned for"
"""The hint of :func:`replay`'s errors: the usual cause is a plan made for another config."""

_MAX_ORDERS = 24
"""Prioritised planning tries every priority order when there are at most this many."""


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
    budget = _check_budget(max_nodes, DEFAULT_MAX_NODES)
    problem = _Problem(config)
    found = problem.search(budget)
    if found.actions is not None:
        plan = _replayed(problem, found.actions, found.agents, "optimal", bound=None, nodes=found.nodes)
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
    problem = _Problem(config)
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
    budget = _check_budget(max_nodes, FEASIBLE_MAX_NODES)
    problem = _Problem(config)
    bound = upper_bound(config).total_return
    candidates, nodes, success = [], 0, False
    for order in problem.priority_orders():
        moves, objective, expanded = problem.prioritized(order)
        nodes += expanded
        if moves is not None:
            actions, agents = problem.interleave(moves)
            candidates.append((actions, agents, objective))
            success = success or all(delivered for _, _, delivered in moves.values())
    if not success:
        found = problem.search(budget, weight=GREEDY_WEIGHT)
        nodes += found.nodes
        if found.actions is not None:
            candidates.append((found.actions, found.agents, found.objective))
    if not candidates:
        raise ValueError(
            "no feasible plan: prioritised planning failed in every priority order and weighted "
            f"A* found none in {budget} nodes; raise max_nodes"
        )
    actions, agents, objective = min(candidates, key=lambda candidate: candidate[2])
    plan = _replayed(problem, actions, agents, "feasible", bound=bound, nodes=nodes)
    problem.check_claim(plan, objective)
    return plan


def replay(env, plan: Plan, *, record: bool = False) -> dict:
    """Run ``plan`` through ``env``'s public AEC API and return the env's metrics.

    ``env`` is a ``WarehouseEnv`` on the plan's config. Returns
    ``env.episode_summary()`` (returns, moves, collisions, delivered, success,
    cycles, makespan, sum_of_costs) plus ``total_return``; with ``record``,
    also ``frames``: ``env.render()`` at the start and after every cycle.
    Raises ``ValueError`` when the plan does not fit the env (an action for
    the wrong robot, too few or too many actions).
    """
    if not isinstance(env, WarehouseEnv):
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
        env.step(action)
        if record and env.cycle != cycle:
            frames.append(env.render())
            cycle = env.cycle
    if k != len(actions):
        raise ValueError(f"the episode ended after {k} of the plan's {len(actions)} actions{_OTHER_CONFIG}")
    metrics = env.episode_summary()
    metrics["total_return"] = sum(metrics["returns"].values())
    if record:
        metrics["frames"] = frames
    return metrics


def _check_budget(max_nodes, default: int) -> int:
    budget = default if max_nodes is None else max_nodes
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise ValueError(f"max_nodes must be a positive int or None, got {max_nodes!r}")
    return budget


def _replayed(problem, actions, agents, kind: str, *, bound: float | None, nodes: int) -> Plan:
    """A :class:`Plan` whose metrics are the env's, from :func:`replay`."""
    names = problem.config.agents
    draft = Plan(
        kind=kind, optimal=kind == "optimal", total_return=math.nan, returns={},
        actions=tuple(actions), agents=tuple(names[i] for i in agents), cycles=0, delivered={},
        collisions={}, bound=math.nan, nodes=nodes,
    )
    metrics = replay(WarehouseEnv(dataclasses.replace(problem.config, render_mode=None)), draft)
    total = metrics["total_return"]
    return dataclasses.replace(
        draft, total_return=total, returns=metrics["returns"], cycles=metrics["cycles"],
        delivered=metrics["delivered"], collisions=metrics["collisions"],
        bound=total if bound is None else bound,
    )


def _integer_scale(values) -> int | None:
    """The smallest power of ten that makes every value an integer (None if above 10**6)."""
    for k in range(7):
        scale = 10**k
        if all(abs(v * scale - round(v * scale)) < 1e-9 for v in values):
            return scale
    return None


@dataclass
class _Found:
    """What one search run ends with."""

    actions: list[int] | None
    agents: list[int] | None
    objective: float
    nodes: int
    lower: float
    exhausted: bool = False


class _Problem:
    """The planning view of one config: a core world, costs, distances and turns.

    Costs are integers (the rewards times a power of ten) when the rewards
    allow, so ties and sums are exact.
    """

    def __init__(self, config: WarehouseConfig):
        if not isinstance(config, WarehouseConfig):
            raise TypeError(f"plan a WarehouseConfig (for example paper_case(5)), got {type(config).__name__}")
        if config.random_maps is not None:
            raise ValueError(
                "the planners need a fixed map, but random_maps draws a new map at every reset; "
                "plan WarehouseConfig.random(rows, cols, n_robots, seed=...) instead"
            )
        rm, rb, rd, rc = config.reward_move, config.reward_blocked, config.reward_delivered, config.reward_closer
        if rm > 0 or rb > 0 or rd < rm or rc < 0:
            raise ValueError(
                "the planners need reward_move <= 0, reward_blocked <= 0, reward_delivered >= "
                f"reward_move and reward_closer >= 0 (got {rm}, {rb}, {rd}, {rc}); with a positive "
                "move reward the best plan is to wander until truncation"
            )
        self.config = config
        self.n = n = config.n_robots
        self.rows, self.cols = config.rows, config.cols
        self.horizon = config.max_cycles
        self.park = config.finished == "park"
        self.obstacles = config.obstacle_mask()
        self.world = Warehouse(
            self.obstacles, config.spawns, config.goals, rewards=(rm, rb, rd),
            remove_finished=not self.park,
        )
        self.world.reset()
        scale = _integer_scale((rm, rb, rd, rc))
        self.scale = scale or 1
        self._exact = scale is not None
        self.bonus = self.cost(rd - rm)
        self.min_cost = min(self.cost(-rm), self.cost(-rb))
        self.closer = self.cost(rc)
        self.static = [shortest_distances(self.obstacles, g).ravel().tolist() for g in config.goals]
        self.spawn_cells = [r * self.cols + c for r, c in config.spawns]
        self.cells_rc = [divmod(k, self.cols) for k in range(self.rows * self.cols)]
        self.base = self.rows * self.cols
        self._distances: dict[int, list[list[int]]] = {}
        self._flags = [tuple(bool(mask >> j & 1) for j in range(n)) for mask in range(1 << n)] if n <= 12 else None
        start_shaping = sum(self.static[j][self.spawn_cells[j]] for j in range(n))
        self.offset = n * self.bonus + self.closer * start_shaping

    # --- units --------------------------------------------------------------------------------

    def cost(self, value: float):
        """A reward-sized value in the search's cost units."""
        return round(value * self.scale) if self._exact else value

    def to_return(self, objective) -> float:
        """The joint return of a plan whose search objective is ``objective``."""
        return (self.offset - objective) / self.scale

    def check_claim(self, plan: Plan, objective) -> None:
        """Raise if the env's replayed return differs from what the search computed."""
        claimed = self.to_return(objective)
        if abs(plan.total_return - claimed) > 1e-6 * max(1.0, abs(claimed)):
            raise RuntimeError(
                f"planner bug: the search expects a joint return of {claimed} but the env's "
                f"replay gives {plan.total_return}"
            )

    def flags(self, mask: int) -> tuple[bool, ...]:
        """The delivered flags of a bit mask."""
        if self._flags is not None:
            return self._flags[mask]
        return tuple(bool(mask >> j & 1) for j in range(self.n))

    def distances(self, mask: int) -> list[list[int]]:
        """Per robot, flat shortest distances to its delivery point; parked robots (in ``mask``) are walls."""
        table = self._distances.get(mask)
        if table is None:
            if self.park and mask:
                walls = self.obstacles.copy()
                for j, (r, c) in enumerate(self.config.goals):
                    if mask >> j & 1:
                        walls[r, c] = True
                table = [shortest_distances(walls, g).ravel().tolist() for g in self.config.goals]
            else:
                table = self.static
            self._distances[mask] = table
        return table

    def penalty(self, j: int, cell: int):
        """Cost of robot ``j`` ending undelivered on ``cell`` at truncation."""
        return self.bonus + self.closer * self.static[j][cell]

    # --- turns -------------------------------------------------------------------------------

    def next_turn(self, mask: int, i: int) -> tuple[int, bool]:
        """The next robot to act after robot ``i`` and whether a new cycle starts (-1: all delivered)."""
        for j in range(i + 1, self.n):
            if not mask >> j & 1:
                return j, False
        for j in range(self.n):
            if not mask >> j & 1:
                return j, True
        return -1, True

    # --- exact search ------------------------------------------------------------------------

    def search(self, budget: int, weight: float = 1) -> _Found:
        """A* without time below the truncation cost; over (state, cycle) if that finds nothing.

        ``weight`` > 1 inflates the heuristic (weighted A*): faster, no longer optimal.
        """
        ceiling = self.horizon * self.min_cost
        found = self._astar(budget, timed=False, ceiling=ceiling, weight=weight) if ceiling > 0 else None
        if found is not None and (found.actions is not None or not found.exhausted):
            return found
        used = 0 if found is None else found.nodes
        timed = self._astar(budget - used, timed=True, ceiling=math.inf, weight=weight)
        timed.nodes += used
        return timed

    def heuristic(self, cells, mask: int, i: int, t: int, timed: bool):
        """Admissible, consistent cost-to-go; None when some robot can no longer deliver (untimed)."""
        dist = self.distances(mask)
        total = 0
        for j in range(self.n):
            if mask >> j & 1:
                continue
            d = dist[j][cells[j]]
            if not timed:
                if d < 0:
                    return None
                total += d * self.min_cost
                continue
            if t == self.horizon:
                total += self.penalty(j, cells[j])
                continue
            left = self.horizon - t - (1 if j < i else 0)
            give_up = self.bonus + left * self.min_cost
            total += min(d * self.min_cost, give_up) if 0 <= d <= left else give_up
        return total

    def _astar(self, budget: int, *, timed: bool, ceiling, weight: float) -> _Found:
        """A* (weighted when ``weight`` > 1); states are packed into single ints to save memory.

        A key packs the cells (``code``), the delivered mask, the robot to act
        (``j``, -1 when all delivered) and, when ``timed``, the cycle ``t``.
        """
        n, base, horizon, cols, rc, world = self.n, self.base, self.horizon, self.cols, self.cells_rc, self.world
        weights = [base**j for j in range(n)]
        masks, turns, times = 1 << n, n + 1, horizon + 1 if timed else 1

        def pack(code: int, mask: int, j: int, t: int) -> int:
            return ((code * masks + mask) * turns + j + 1) * times + t

        start = tuple(self.spawn_cells)
        start_key = pack(sum(c * w for c, w in zip(start, weights)), 0, 0, 0)
        h0 = self.heuristic(start, 0, 0, 0, timed)
        if h0 is None or h0 >= ceiling:
            return _Found(None, None, math.inf, 0, math.inf if h0 is None else h0, exhausted=True)
        g_of = {start_key: 0}
        parent = {start_key: -1}
        counter = itertools.count()
        heap = [(h0 * weight, h0, 0, 0, start_key)]
        expanded = 0
        while heap:
            f, h, _, g, key = heapq.heappop(heap)
            if g > g_of[key]:
                continue
            rest, t = divmod(key, times)
            rest, i = divmod(rest, turns)
            code, mask = divmod(rest, masks)
            i -= 1
            if i < 0 or (timed and t == horizon):
                actions, agents = self._path(parent, key, times, turns)
                return _Found(actions, agents, g + h, expanded, g + h)
            if expanded >= budget:
                return _Found(None, None, math.inf, expanded, f if weight == 1 else 0)
            expanded += 1
            cells = tuple(code // w % base for w in weights)
            snapshot = (tuple(rc[k] for k in cells), self.flags(mask))
            start_cell, dist_i = cells[i], self.distances(mask)[i]
            same_turn, same_t = self.next_turn(mask, i)
            world.restore(snapshot)
            for action in range(N_ACTIONS):
                outcome, reward = world.move(i, action)
                r, c = world.positions[i]
                cell = r * cols + c
                if outcome == MOVED:
                    world.move(i, _REVERSE[action])
                elif outcome == DELIVERED:
                    world.restore(snapshot)
                new_code = code + (cell - start_cell) * weights[i]
                new_g = g + self.cost(-reward)
                if outcome == DELIVERED:
                    new_g += self.bonus
                    new_mask = mask | (1 << i)
                    j, wraps = self.next_turn(new_mask, i)
                else:
                    new_mask, j, wraps = mask, same_turn, same_t
                new_t = t + 1 if wraps and timed else t
                new_key = pack(new_code, new_mask, j, new_t)
                if new_g >= g_of.get(new_key, math.inf):
                    continue
                if j < 0:
                    new_h = 0
                elif timed or outcome == DELIVERED:
                    new_h = self.heuristic(cells[:i] + (cell,) + cells[i + 1 :], new_mask, j, new_t, timed)
                    if new_h is None:
                        continue
                else:
                    new_h = h + (dist_i[cell] - dist_i[start_cell]) * self.min_cost
                if new_g + new_h >= ceiling:
                    continue
                g_of[new_key] = new_g
                parent[new_key] = key * N_ACTIONS + action
                heapq.heappush(heap, (new_g + weight * new_h, new_h, -next(counter), new_g, new_key))
        return _Found(None, None, math.inf, expanded, math.inf, exhausted=True)

    @staticmethod
    def _path(parent: dict, key: int, times: int, turns: int) -> tuple[list[int], list[int]]:
        """Actions and acting robots from the start to ``key``."""
        actions, agents = [], []
        while parent[key] >= 0:
            key, action = divmod(parent[key], N_ACTIONS)
            actions.append(action)
            agents.append(key // times % turns - 1)
        return actions[::-1], agents[::-1]

    # --- single-robot optimum (the bound) ----------------------------------------------------

    def single_robot_optimum(self, j: int) -> tuple[float, bool]:
        """Robot ``j``'s best return alone on the map, and whether that best delivers."""
        d = self.static[j][self.spawn_cells[j]]
        c = self.config
        wander = self.horizon * max(c.reward_move, c.reward_blocked) + c.reward_closer * (d - 1)
        if d > self.horizon:
            return wander, False
        deliver = c.reward_delivered + (d - 1) * c.reward_move + c.reward_closer * d
        return (deliver, True) if deliver >= wander else (wander, False)

    # --- prioritised planning ----------------------------------------------------------------

    def priority_orders(self) -> list[tuple[int, ...]]:
        """The priority orders prioritised planning tries (see :func:`feasible_plan`)."""
        robots = range(self.n)
        if math.factorial(self.n) <= _MAX_ORDERS:
            return list(itertools.permutations(robots))
        trip = [self.static[j][self.spawn_cells[j]] for j in robots]
        orders = [
            tuple(robots), tuple(reversed(robots)),
            tuple(sorted(robots, key=lambda j: (-trip[j], j))), tuple(sorted(robots, key=lambda j: (trip[j], j))),
        ]
        return list(dict.fromkeys(orders))

    def prioritized(self, order) -> tuple[dict | None, float, int]:
        """Plan robots in ``order``: ``({robot: (actions, cells, delivered)}, objective, nodes)``.

        The objective is the sum of the robots' search costs; the plan is None
        (objective inf) when some robot finds no plan.
        """
        planned: dict[int, tuple[list[int], list[int], bool]] = {}
        entries: dict[int, list[int]] = defaultdict(list)
        nodes, objective = 0, 0
        for i in order:
            result, cost, expanded = self._plan_one(i, planned, entries)
            nodes += expanded
            if result is None:
                return None, math.inf, nodes
            planned[i] = result
            objective += cost
            actions, cells, _ = result
            for c in range(len(actions)):
                if cells[c + 1] != cells[c]:
                    entries[cells[c + 1]].append(c * self.n + i)
            for ticks in entries.values():
                ticks.sort()
        return planned, objective, nodes

    def _plan_one(self, i: int, planned: dict, entries: dict):
        """A* for robot ``i`` over (cycle, cell) among the planned robots' fixed moves.

        Returns ``((actions, cells, delivered), cost, nodes)``, or ``(None, inf, nodes)``.
        """
        n, horizon, cols = self.n, self.horizon, self.cols
        members = sorted([*planned, i])
        local = members.index(i)
        world = Warehouse(
            self.obstacles, [self.config.spawns[j] for j in members], [self.config.goals[j] for j in members],
            rewards=(self.config.reward_move, self.config.reward_blocked, self.config.reward_delivered),
            remove_finished=not self.park,
        )
        world.reset()

        def others_at(c: int):
            """Cells and delivered flags of the planned robots when robot i makes its move of cycle c."""
            positions, done = [], []
            for j in members:
                if j == i:
                    positions.append(None)
                    done.append(False)
                    continue
                _, cells, delivered = planned[j]
                k = min(c + 1 if j < i else c, len(cells) - 1)
                positions.append(self.cells_rc[cells[k]])
                done.append(delivered and k == len(cells) - 1)
            return positions, done

        def entered(cell: int, after: int, before: float) -> bool:
            """Whether a planned robot enters ``cell`` at a tick strictly between ``after`` and ``before``."""
            ticks = entries.get(cell)
            if not ticks:
                return False
            k = bisect_right(ticks, after)
            return k < len(ticks) and ticks[k] < before

        last_entry = max((ticks[-1] for ticks in entries.values() if ticks), default=-1)
        parked = sum(1 << j for j, (_, _, delivered) in planned.items() if delivered)
        settled = self.distances(parked)[i]

        def heuristic(c: int, cell: int):
            """Static distances while planned robots still move, then with the parked ones as walls."""
            d = self.static[i][cell] if c * n + i <= last_entry else settled[cell]
            left = horizon - c
            give_up = self.bonus + left * self.min_cost
            return min(d * self.min_cost, give_up) if 0 <= d <= left else give_up

        spawn = self.spawn_cells[i]
        if entered(spawn, -1, i):
            return None, math.inf, 0
        start = (0, spawn)
        g_of = {(start, False): 0}
        parent = {(start, False): None}
        closed = set()
        counter = itertools.count()
        h0 = heuristic(0, spawn)
        heap = [(h0, h0, 0, start, False)]
        expanded = 0
        snapshots: dict[int, tuple] = {}
        while heap:
            f, h, _, key, final = heapq.heappop(heap)
            if final:
                return self._single_path(parent, key, final), f, expanded
            if key in closed:
                continue
            closed.add(key)
            expanded += 1
            c, cell = key
            g = f - h
            if c not in snapshots:
                snapshots[c] = others_at(c)
            positions, done = snapshots[c]
            positions = list(positions)
            positions[local] = self.cells_rc[cell]
            tick = c * n + i
            for action in range(N_ACTIONS):
                world.restore((tuple(positions), tuple(done)))
                outcome, reward = world.move(local, action)
                r, cc = world.positions[local]
                new_cell = r * cols + cc
                delivered = outcome == DELIVERED
                cost = self.cost(-reward) + (self.bonus if delivered else 0)
                if delivered:
                    if self.park and entered(new_cell, tick, math.inf):
                        continue
                    new_key, new_h, end = (c + 1, new_cell), 0, "delivered"
                else:
                    if entered(new_cell, tick, tick + n):
                        continue
                    new_key = (c + 1, new_cell)
                    if c + 1 == horizon:
                        new_h, end = self.penalty(i, new_cell), "truncated"
                    else:
                        new_h, end = heuristic(c + 1, new_cell), False
                if new_key in closed and not end:
                    continue
                new_g = g + cost
                if new_g >= g_of.get((new_key, end), math.inf):
                    continue
                g_of[(new_key, end)] = new_g
                parent[(new_key, end)] = ((key, False), action)
                heapq.heappush(heap, (new_g + new_h, new_h, -next(counter), new_key, end))
        return None, math.inf, expanded

    def _single_path(self, parent: dict, key, end) -> tuple[list[int], list[int], bool]:
        actions, cells = [], [key[1]]
        node = (key, end)
        while parent[node] is not None:
            node, action = parent[node]
            actions.append(action)
            cells.append(node[0][1])
        return actions[::-1], cells[::-1], end == "delivered"

    def interleave(self, moves: dict) -> tuple[list[int], list[int]]:
        """Per-robot action lists merged into AEC turn order (finished robots skipped)."""
        actions, agents = [], []
        longest = max(len(acts) for acts, _, _ in moves.values())
        for c in range(longest):
            for j in range(self.n):
                acts = moves[j][0]
                if c < len(acts):
                    actions.append(acts[c])
                    agents.append(j)
        return actions, agents
