"""ASCII maps, the report's preset map, and random solvable maps.

Legend of an ASCII map (blanks between cells are ignored, blank lines too):

=========  ==========================================================
``.``      free cell
``#``      obstacle (shelf)
``A``-``Z``  spawn of robot_0, robot_1, ... in letter order
``a``-``z``  delivery point of the robot with the same (upper-case) letter
=========  ==========================================================

Where a cell is both one robot's spawn and another robot's delivery point (the
report's corners), the map marks the spawn and the delivery points are given
separately (``goals=[(row, col), ...]`` in robot order).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from warehouse_env.geometry import Cell, connected_components

FREE_CHAR, OBSTACLE_CHAR = ".", "#"


class ParsedMap(NamedTuple):
    """A map as plain data: size, obstacle cells, spawns and goals in robot order."""

    rows: int
    cols: int
    obstacles: tuple[Cell, ...]
    spawns: tuple[Cell, ...]
    goals: tuple[Cell, ...] | None


PAPER_MAP = """
A . . . # . . . . B
. . . . . . . . . .
. . . . . . . . . .
. . . . . . . . . .
. . . . . . . . . #
# . . . . . . . . .
. . . . . . . . . .
. . . . . . . . . .
. . . . . . . . . .
C . . . . # . . . D
"""
"""The report's Figure 3 (its Table III and text fix what the figure leaves open): 4 obstacles, robots
in the corners."""

PAPER_GOALS: tuple[Cell, ...] = ((9, 9), (9, 0), (0, 9), (0, 0))
"""Each corner robot delivers to the diagonally opposite corner."""


def parse_ascii(text: str) -> ParsedMap:
    """Parse an ASCII map (legend in the module docstring).

    Returns the goals found as lower-case letters, or ``None`` when the map has
    none (then they must be given separately). Raises ``ValueError`` naming the
    row and column of the first bad character, a ragged row, or a letter that is
    missing or repeated.
    """
    if not isinstance(text, str):
        raise TypeError(f"an ASCII map must be a str, got {type(text).__name__}")
    lines = [line.replace(" ", "").replace("\t", "") for line in text.splitlines()]
    lines = [line for line in lines if line]
    if not lines:
        raise ValueError("the ASCII map is empty: give at least one row of cells")
    cols = len(lines[0])
    obstacles, spawns, goals = [], {}, {}
    for r, line in enumerate(lines):
        if len(line) != cols:
            raise ValueError(
                f"ASCII map row {r} has {len(line)} cells but row 0 has {cols}: "
                "every row must have the same number of cells"
            )
        for c, ch in enumerate(line):
            if ch == FREE_CHAR:
                continue
            if ch == OBSTACLE_CHAR:
                obstacles.append((r, c))
            elif "A" <= ch <= "Z" or "a" <= ch <= "z":
                table = spawns if ch.isupper() else goals
                if ch in table:
                    raise ValueError(
                        f"ASCII map row {r}, column {c}: letter {ch!r} appears twice "
                        f"(first at {table[ch]}); each robot has one spawn and one delivery point"
                    )
                table[ch] = (r, c)
            else:
                raise ValueError(
                    f"ASCII map row {r}, column {c}: unknown character {ch!r}; use '.' free, "
                    "'#' obstacle, 'A'-'Z' spawns, 'a'-'z' delivery points"
                )
    letters = sorted(spawns)
    expected = [chr(ord("A") + k) for k in range(len(letters))]
    if letters != expected:
        raise ValueError(
            f"ASCII map spawns must be the letters {''.join(expected) or 'A...'} in order, "
            f"got {''.join(letters) or 'none'}"
        )
    stray = sorted(set(goals) - {ch.lower() for ch in letters})
    if stray:
        raise ValueError(f"ASCII map delivery point(s) {stray} have no robot with that capital letter")
    parsed_goals = None
    if goals:
        missing = [ch for ch in letters if ch.lower() not in goals]
        if missing:
            raise ValueError(
                f"ASCII map has delivery points for some robots but none for {missing}: "
                "mark them all, or pass goals=[...] for every robot"
            )
        parsed_goals = tuple(goals[ch.lower()] for ch in letters)
    return ParsedMap(
        rows=len(lines),
        cols=cols,
        obstacles=tuple(obstacles),
        spawns=tuple(spawns[ch] for ch in letters),
        goals=parsed_goals,
    )


def to_ascii(rows: int, cols: int, obstacles, spawns, goals=None) -> str:
    """Draw a map in the legend above; goals that share a spawn's cell are left out."""
    grid = [[FREE_CHAR] * cols for _ in range(rows)]
    for r, c in obstacles:
        grid[r][c] = OBSTACLE_CHAR
    for k, (r, c) in enumerate(goals or ()):
        grid[r][c] = chr(ord("a") + k)
    for k, (r, c) in enumerate(spawns):
        grid[r][c] = chr(ord("A") + k)
    return "\n".join(" ".join(row) for row in grid)


def random_map(
    rows: int, cols: int, n_robots: int, density: float, rng: np.random.Generator
) -> ParsedMap:
    """Draw a map in which every robot can reach its delivery point.

    Obstacles fall on each cell with probability ``density``; spawns and goals
    (all distinct) are then drawn from the largest free region, so every
    robot's delivery point is reachable from its spawn. Redraws (at most 100
    times) if that region has fewer than ``2 * n_robots`` cells.
    """
    if not 0.0 <= density < 1.0:
        raise ValueError(f"obstacle density must be in [0, 1), got {density}")
    if 2 * n_robots > rows * cols:
        raise ValueError(
            f"{n_robots} robots need {2 * n_robots} distinct spawn and delivery cells "
            f"but a {rows}x{cols} grid has {rows * cols}"
        )
    for _ in range(100):
        obstacles = rng.random((rows, cols)) < density
        labels = connected_components(obstacles)
        if labels.max() < 0:
            continue
        counts = np.bincount(labels[labels >= 0].ravel())
        region = np.flatnonzero(labels.ravel() == int(np.argmax(counts)))
        if region.size < 2 * n_robots:
            continue
        picks = rng.choice(region, size=2 * n_robots, replace=False)
        cells = [(int(k) // cols, int(k) % cols) for k in picks]
        obstacle_cells = tuple(zip(*np.nonzero(obstacles)))
        return ParsedMap(
            rows=rows,
            cols=cols,
            obstacles=tuple((int(r), int(c)) for r, c in obstacle_cells),
            spawns=tuple(cells[:n_robots]),
            goals=tuple(cells[n_robots:]),
        )
    raise ValueError(
        f"could not draw a solvable {rows}x{cols} map for {n_robots} robots at obstacle "
        f"density {density} in 100 tries; lower the density or the number of robots"
    )
