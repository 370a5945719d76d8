"""Rendering: a text grid, an RGB image from numpy, and a pygame window.

``ansi`` and ``rgb_array`` need nothing beyond numpy. ``human`` imports pygame
when the env is made (``pip install "warehouse-env[render]"``) and opens the
window when the first frame is shown.
"""

from __future__ import annotations

import numpy as np

from warehouse_env.core import Warehouse

CELL_PIXELS = 32
"""Side of one cell in an ``rgb_array`` image; the colours below are the image's (the HTML replay draws with
them too)."""
BACKGROUND = (245, 245, 240)
GRIDLINE = (200, 200, 195)
SHELF = (90, 70, 50)
PIP = (255, 255, 255)
"""Colour of the delivery pips drawn on a robot under lifelong tasks."""
PALETTE = np.array(
    [
        (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
        (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
    ],
    dtype=np.uint8,
)


def robot_letter(i: int) -> str:
    """A, B, ..., Z, then robot indices beyond 25 as digits modulo 10."""
    return chr(ord("A") + i) if i < 26 else str(i % 10)


def ansi(world: Warehouse) -> str:
    """The grid as text: ``#`` obstacle, ``A``.. robots, ``a``.. their pending delivery points.

    A robot that has delivered is shown in lower case on its delivery point
    (unless removed from the grid). Under lifelong tasks a last line counts
    each robot's deliveries, ``deliveries: A 2, B 0``.
    """
    rows = [["."] * world.cols for _ in range(world.rows)]
    for r, c in zip(*np.nonzero(world.obstacles)):
        rows[r][c] = "#"
    for i, (r, c) in enumerate(world.goals):
        if not world.done[i]:
            rows[r][c] = robot_letter(i).lower()
    for i, (r, c) in enumerate(world.positions):
        if world.on_grid(i):
            letter = robot_letter(i)
            rows[r][c] = letter.lower() if world.done[i] else letter
    lines = [" ".join(row) for row in rows]
    if world.lifelong:
        lines.append("deliveries: " + ", ".join(f"{robot_letter(i)} {n}" for i, n in enumerate(world.deliveries)))
    return "\n".join(lines) + "\n"


def pip_geometry(cell: int) -> tuple[int, int, int]:
    """``(side, pitch, per_row)`` of the delivery pips on a robot's square in a ``cell``-pixel cell.

    Pip ``k`` (0-based) of a robot whose square starts at ``(y0, x0)`` is the
    ``side`` by ``side`` square at ``(y0 + 1 + pitch * (per_row - 1 - k //
    per_row), x0 + 1 + pitch * (k % per_row))``: rows of ``per_row`` pips fill
    the square from the bottom up, so at most ``per_row ** 2`` pips show.
    """
    m = max(cell // 8, 1)
    side = max(m // 2, 1)
    pitch = side + 1
    return side, pitch, (cell - 4 * m + 1 - 1) // pitch


def rgb_array(world: Warehouse, cell: int = CELL_PIXELS) -> np.ndarray:
    """An ``(rows * cell, cols * cell, 3)`` uint8 image of the grid.

    Shelves are dark squares, each robot a disc-like square in its colour, each
    pending delivery point a hollow square in its robot's colour (the
    robots' current ones, ``world.goals``). Under lifelong tasks each robot's
    square carries one white pip per delivery (:func:`pip_geometry`).
    """
    image = np.empty((world.rows * cell, world.cols * cell, 3), dtype=np.uint8)
    image[:] = BACKGROUND
    image[::cell, :] = GRIDLINE
    image[:, ::cell] = GRIDLINE
    m = max(cell // 8, 1)
    for r, c in zip(*np.nonzero(world.obstacles)):
        image[r * cell + 1 : (r + 1) * cell, c * cell + 1 : (c + 1) * cell] = SHELF
    for i, (r, c) in enumerate(world.goals):
        if world.done[i]:
            continue
        colour = PALETTE[i % len(PALETTE)]
        y, x = r * cell, c * cell
        image[y + m : y + cell - m + 1, x + m : x + 2 * m] = colour
        image[y + m : y + cell - m + 1, x + cell - 2 * m + 1 : x + cell - m + 1] = colour
        image[y + m : y + 2 * m, x + m : x + cell - m + 1] = colour
        image[y + cell - 2 * m + 1 : y + cell - m + 1, x + m : x + cell - m + 1] = colour
    for i, (r, c) in enumerate(world.positions):
        if not world.on_grid(i):
            continue
        colour = PALETTE[i % len(PALETTE)]
        inset = 2 * m if not world.done[i] else 3 * m
        y0, x0 = r * cell + inset, c * cell + inset
        image[y0 : (r + 1) * cell - inset + 1, x0 : (c + 1) * cell - inset + 1] = colour
        if world.lifelong:
            side, pitch, per_row = pip_geometry(cell)
            for k in range(min(world.deliveries[i], per_row * per_row)):
                y = y0 + 1 + pitch * (per_row - 1 - k // per_row)
                x = x0 + 1 + pitch * (k % per_row)
                image[y : y + side, x : x + side] = PIP
    return image


class HumanWindow:
    """A pygame window showing :func:`rgb_array` frames at ``fps``.

    Imports pygame at once (an ``ImportError`` naming the ``render`` extra when
    it is missing); the window opens at the first :meth:`show`.
    """

    def __init__(self, fps: int):
        try:
            import pygame
        except ImportError as err:
            raise ImportError(
                'render_mode="human" needs pygame: pip install "warehouse-env[render]" '
                '(or use render_mode="rgb_array" / "ansi", which need nothing extra)'
            ) from err
        self._pygame = pygame
        self._fps = fps
        self._screen = None
        self._clock = None

    def show(self, frame: np.ndarray) -> None:
        """Draw one frame, opening the window on the first call."""
        pygame = self._pygame
        if self._screen is None:
            pygame.init()
            pygame.display.set_caption("warehouse")
            self._screen = pygame.display.set_mode((frame.shape[1], frame.shape[0]))
            self._clock = pygame.time.Clock()
        pygame.event.pump()
        surface = pygame.surfarray.make_surface(frame.swapaxes(0, 1))
        self._screen.blit(surface, (0, 0))
        pygame.display.flip()
        self._clock.tick(self._fps)

    def close(self) -> None:
        """Close the window if it is open."""
        if self._screen is not None:
            self._pygame.display.quit()
            self._pygame.quit()
            self._screen = None
