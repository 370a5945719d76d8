"""The planning view of one config: the core world, costs in exact units, distances, the heuristic's parts."""

from __future__ import annotations

from dataclasses import dataclass

from warehouse_env.config import WarehouseConfig
from warehouse_env.core import Warehouse, shortest_distances


def _integer_scale(values) -> int | None:
    """The smallest power of ten that makes every value an integer (None if above 10**6)."""
    for k in range(7):
        scale = 10**k
        if all(abs(v * scale - round(v * scale)) < 1e-9 for v in values):
            return scale
    return None


@dataclass
class Found:
    """What one search run ends with."""

    actions: list[int] | None
    agents: list[int] | None
    objective: float
    nodes: int
    lower: float
    exhausted: bool = False


class Problem:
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
        if config.lifelong:
            raise ValueError("the planners plan one-shot tasks (every robot delivers once); for tasks='lifelong' "
                             "use the lifelong baseline of warehouse_env.planning, or plan with tasks='one-shot'")
        if config.wait_action:
            raise ValueError("the planners plan the report's four moves; plan the config with wait_action=False")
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

    def check_claim(self, plan, objective) -> None:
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
