"""The one configuration of a warehouse: a frozen, validated dataclass.

Every field is documented once, here, and checked in ``__post_init__`` so that
bad input fails before anything is built (the map's own checks, its cells on
the grid and each goal reachable, are in :mod:`warehouse_env.map_checks`). Make variants with
``dataclasses.replace`` or with keyword overrides to ``warehouse_env.env``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from warehouse_env.geometry import N_ACTIONS
from warehouse_env.layouts import PAPER_GOALS, PAPER_MAP, parse_ascii, random_map
from warehouse_env.map_checks import cells_of, check_map, check_tasks
from warehouse_env.report import CASE_NUMBERS, CASES
from warehouse_env.validation import check_bool, check_choice, check_int, check_number

Cell = tuple[int, int]
ObservationMode = Literal["paper", "channels", "local"]
FinishedMode = Literal["park", "remove"]
TaskMode = Literal["one-shot", "lifelong"]
RenderMode = Literal["human", "ansi", "rgb_array"]

OBSERVATION_MODES = get_args(ObservationMode)
FINISHED_MODES = get_args(FinishedMode)
TASK_MODES = get_args(TaskMode)
RENDER_MODES = get_args(RenderMode)

MAX_CELLS = 1_000_000
"""The most cells (``rows * cols``) a grid may have, 1000 x 1000 for example.

Every robot's observation, the state and the planner's tables hold one entry
per cell, so far bigger grids exhaust memory; a bigger ``rows * cols`` is
refused before anything is allocated."""

_PAPER = parse_ascii(PAPER_MAP)


@dataclass(frozen=True, kw_only=True)
class WarehouseConfig:
    """Everything that defines a warehouse episode.

    The defaults are the report's case 5: the 10 x 10 preset map with 4
    obstacles and 4 robots delivering corner to opposite corner.
    """

    rows: int = _PAPER.rows
    """Number of grid rows (row 0 at the top); ``rows * cols`` is at most :data:`MAX_CELLS`."""
    cols: int = _PAPER.cols
    """Number of grid columns (col 0 at the left); ``rows * cols`` is at most :data:`MAX_CELLS`."""
    obstacles: tuple[Cell, ...] = _PAPER.obstacles
    """Cells ``(row, col)`` holding a shelf; robots cannot enter them."""
    spawns: tuple[Cell, ...] = _PAPER.spawns
    """Start cell of each robot, in turn order (robot_0 first); all distinct."""
    goals: tuple[Cell, ...] = PAPER_GOALS
    """Delivery point of each robot, in the same order; all distinct, each
    reachable from its robot's spawn around the obstacles."""
    reward_move: float = -0.1
    """Reward of a move to a cell that is not the robot's delivery point."""
    reward_blocked: float = -2.0
    """Reward of a blocked move (wall, obstacle or robot), instead of ``reward_move``."""
    reward_delivered: float = 10.0
    """Reward of the move that enters the robot's delivery point."""
    reward_closer: float = 0.0
    """Optional shaping (off at 0): each move adds ``reward_closer * (d_before -
    d_after)``, d the shortest-path distance to the robot's delivery point, so
    moving closer earns and moving away costs. Not in the report's model."""
    max_cycles: int = 500
    """The episode is truncated (never terminated) after this many cycles."""
    observation: ObservationMode = "paper"
    """``"paper"``: the report's rows x cols int8 matrix (0 empty, 1 this robot,
    2 another robot, 3 obstacle). ``"channels"``: float32 one-hot planes
    ``(4, rows, cols)``: obstacles, this robot, other robots, this robot's
    delivery point. ``"local"``: float32 planes ``(3, 2r+1, 2r+1)`` centred on
    the robot (r = ``view_radius``): blocked cells (obstacles and outside the
    grid), other robots, and the delivery point, projected onto the window's
    border when it lies outside."""
    view_radius: int = 2
    """Radius r of the ``"local"`` view; must stay 2 unless ``observation="local"``."""
    finished: FinishedMode = "park"
    """What a robot does once delivered: ``"park"`` stays on its delivery point
    and blocks that cell; ``"remove"`` leaves the grid."""
    tasks: TaskMode = "one-shot"
    """``"one-shot"`` (the report's): each robot delivers once, then is done
    (see ``finished``); the episode ends when all have delivered.
    ``"lifelong"`` (rware's and POGEMA's task): a robot that enters its
    delivery point counts a delivery (``reward_delivered``) and at once gets a
    new one, drawn by the env's seeded stream uniformly from ``task_cells``
    (not its own cell, not another robot's current delivery point); robots
    never finish and the episode ends by truncation at ``max_cycles``. Needs
    an observation that shows delivery points (``"channels"`` or ``"local"``)."""
    task_cells: tuple[Cell, ...] | None = None
    """Where lifelong delivery points are drawn (``tasks="lifelong"`` only).
    None: every free cell of the robots' region (the map's free cells that
    the spawns can reach); else a list of such cells, more than there are
    robots."""
    wait_action: bool = False
    """Add a fifth action, 4 (wait): the robot stays put, pays ``reward_move``
    and is never blocked. False: the report's four moves."""
    fixed_agents: bool = False
    """False: a finished robot leaves ``agents`` at the end of its cycle.
    True: it stays in ``agents`` as a no-op (reward 0, action ignored) until the
    episode ends, for libraries that need a fixed set of agents."""
    action_mask: bool = False
    """Put ``infos[robot]["action_mask"]`` (int8, 1 = the move is not blocked
    by a wall or an obstacle) in every robot's info."""
    flatten: bool = False
    """Give each observation as one float32 vector (the mode's array in C
    order, cast to float32): the input that the default models of RLlib,
    BenchMARL, AgileRL, TorchRL and Stable-Baselines3 take."""
    mask_in_observation: bool = False
    """Make each observation PettingZoo's classic Dict ``{"observation": ...,
    "action_mask": int8 (4,)}`` (the mask of ``action_mask``), where Tianshou
    and other libraries look for the mask."""
    random_maps: float | None = None
    """None: the map above is used every episode. A float d in [0, 0.9]: every
    ``reset`` draws a new solvable map of the same size and robot count with
    obstacle density d from the env's seeded generator."""
    render_mode: RenderMode | None = None
    """``"ansi"``, ``"rgb_array"``, ``"human"`` (needs the ``render`` extra) or None."""

    def __new__(cls, *args, **fields):
        """Refuse unknown field names with the list of the fields (before the generated ``__init__``)."""
        check_fields(fields)
        return super().__new__(cls)

    def __post_init__(self):
        for name in ("rows", "cols", "max_cycles", "view_radius"):
            object.__setattr__(self, name, check_int(name, getattr(self, name), minimum=1))
        _check_size(self.rows, self.cols)
        for name in ("reward_move", "reward_blocked", "reward_delivered", "reward_closer"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise TypeError(f"{name} must be a finite number, got {value!r}")
            object.__setattr__(self, name, float(value))
        for name in ("fixed_agents", "action_mask", "flatten", "mask_in_observation"):
            check_bool(name, getattr(self, name))
        check_choice("observation", self.observation, OBSERVATION_MODES)
        check_choice("finished", self.finished, FINISHED_MODES)
        check_choice("tasks", self.tasks, TASK_MODES)
        check_bool("wait_action", self.wait_action)
        if self.render_mode is not None:
            check_choice("render_mode", self.render_mode, RENDER_MODES)
        if self.observation != "local" and self.view_radius != 2:
            raise ValueError(
                f"view_radius={self.view_radius} only applies to observation='local' "
                f"(got observation={self.observation!r}); leave view_radius at 2 or use 'local'"
            )
        if self.random_maps is not None:
            object.__setattr__(self, "random_maps", _check_density("random_maps", self.random_maps, or_none=True))
        for name in ("obstacles", "spawns", "goals"):
            object.__setattr__(self, name, cells_of(name, getattr(self, name), self.rows, self.cols))
        if self.task_cells is not None:
            object.__setattr__(self, "task_cells", cells_of("task_cells", self.task_cells, self.rows, self.cols))
        check_map(self)
        check_tasks(self)

    @property
    def n_robots(self) -> int:
        """Number of robots (the length of ``spawns``)."""
        return len(self.spawns)

    @property
    def n_actions(self) -> int:
        """Number of actions: 4 moves, and the wait action (4) with ``wait_action``."""
        return N_ACTIONS + self.wait_action

    @property
    def lifelong(self) -> bool:
        """Whether ``tasks`` is ``"lifelong"``."""
        return self.tasks == "lifelong"

    @property
    def agents(self) -> list[str]:
        """The robots' names, in turn order."""
        return [f"robot_{i}" for i in range(self.n_robots)]

    def obstacle_mask(self) -> np.ndarray:
        """bool ``(rows, cols)``, True on obstacles."""
        mask = np.zeros((self.rows, self.cols), dtype=bool)
        for r, c in self.obstacles:
            mask[r, c] = True
        return mask

    @classmethod
    def from_ascii(cls, text: str, **fields) -> WarehouseConfig:
        """Build a config from an ASCII map (legend in ``warehouse_env.layouts``).

        Delivery points come from the map's lower-case letters or from
        ``goals=[(row, col), ...]`` in robot order (not both).
        """
        parsed = parse_ascii(text)
        for name in ("rows", "cols", "obstacles", "spawns"):
            if name in fields:
                raise TypeError(f"from_ascii takes {name} from the map; do not pass {name}=")
        if parsed.goals is not None and "goals" in fields:
            raise ValueError("the map marks delivery points and goals= was given too: use one")
        if parsed.goals is None and "goals" not in fields:
            raise ValueError(
                "the map marks no delivery points: mark them with lower-case letters "
                "or pass goals=[(row, col), ...] in robot order"
            )
        goals = fields.pop("goals", parsed.goals)
        return cls(
            rows=parsed.rows, cols=parsed.cols, obstacles=parsed.obstacles,
            spawns=parsed.spawns, goals=goals, **fields,
        )

    @classmethod
    def random(
        cls, rows: int, cols: int, n_robots: int, density: float = 0.1, *, seed: int, **fields
    ) -> WarehouseConfig:
        """A random solvable map (every robot can reach its delivery point around the obstacles).

        Each cell holds an obstacle with probability ``density`` (in [0, 0.9]);
        ``seed`` fixes the draw (see :func:`warehouse_env.layouts.random_map`);
        ``rows * cols`` is at most :data:`MAX_CELLS`.
        """
        for name in ("obstacles", "spawns", "goals"):
            if name in fields:
                raise TypeError(f"random draws {name}; do not pass {name}=")
        check_int("rows", rows, minimum=1)
        check_int("cols", cols, minimum=1)
        _check_size(rows, cols)
        check_int("n_robots", n_robots, minimum=1)
        density = _check_density("density", density)
        parsed = random_map(rows, cols, n_robots, density, np.random.default_rng(seed))
        return cls(
            rows=rows, cols=cols, obstacles=parsed.obstacles, spawns=parsed.spawns,
            goals=parsed.goals, **fields,
        )


def paper_case(k: int, **fields) -> WarehouseConfig:
    """The config of the report's case ``k`` (1..5, Table III).

    Cases 1, 2, 3 and 5 use the preset map with its 4 obstacles, case 4 the same
    corners without obstacles. Case 1 has robot A only; cases 2 and 3 robots A
    and B; cases 4 and 5 all four. Keyword fields override the preset.
    """
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or int(k) not in CASES:
        raise ValueError(f"unknown paper case {k!r}: the report has cases "
                         f"{', '.join(map(str, CASE_NUMBERS[:-1]))} and {CASE_NUMBERS[-1]}")
    case = CASES[int(k)]
    n = case.robots
    preset = {
        "obstacles": _PAPER.obstacles if case.obstacles else (),
        "spawns": _PAPER.spawns[:n],
        "goals": PAPER_GOALS[:n],
    }
    return WarehouseConfig(**{**preset, **fields})


FIELD_NAMES = frozenset(f.name for f in dataclasses.fields(WarehouseConfig))
"""The names of the ``WarehouseConfig`` fields: the options every factory accepts."""


def check_fields(fields: dict) -> None:
    """Raise a ``TypeError`` naming the keys of ``fields`` that are not config fields."""
    unknown = sorted(set(fields) - FIELD_NAMES)
    if unknown:
        raise TypeError(
            f"unknown warehouse option(s) {unknown}; the options are the WarehouseConfig "
            f"fields: {', '.join(sorted(FIELD_NAMES))}"
        )


def _check_size(rows: int, cols: int) -> None:
    if rows * cols > MAX_CELLS:
        raise ValueError(
            f"a grid of rows={rows} x cols={cols} has {rows * cols:,} cells, more than the {MAX_CELLS:,} "
            "of warehouse_env.config.MAX_CELLS (1000 x 1000 for example): use fewer rows or cols, "
            f"so that rows * cols <= {MAX_CELLS:,}"
        )


def _check_density(name: str, value, *, or_none: bool = False) -> float:
    try:
        return check_number(name, value, low=0.0, high=0.9)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be {'None or ' if or_none else ''}an obstacle density in [0, 0.9], got {value!r}"
        ) from None
