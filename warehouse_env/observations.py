"""Observation encoders: what one robot sees of a :class:`~warehouse_env.core.Warehouse`.

Each encoder has a cached ``space`` and is called as ``encoder(i)`` for robot
``i``; the returned array always has the space's dtype and is a fresh copy.
:class:`FlatEncoder` and :class:`MaskedEncoder` wrap another encoder (the
config's ``flatten`` and ``mask_in_observation``).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from warehouse_env.core import OBSTACLE, ROBOT, SELF, Warehouse


class PaperEncoder:
    """The report's state: the whole grid, 0 empty, 1 this robot, 2 another robot, 3 obstacle."""

    def __init__(self, world: Warehouse):
        self.world = world
        self.space = spaces.Box(0, 3, (world.rows, world.cols), dtype=np.int8)

    def __call__(self, i: int) -> np.ndarray:
        world = self.world
        obs = world.cells.copy()
        obs[world.positions[i]] = SELF
        return obs


class ChannelsEncoder:
    """One-hot planes ``(4, rows, cols)``: obstacles, this robot, other robots, own delivery point."""

    def __init__(self, world: Warehouse):
        self.world = world
        self.space = spaces.Box(0.0, 1.0, (4, world.rows, world.cols), dtype=np.float32)

    def __call__(self, i: int) -> np.ndarray:
        world = self.world
        obs = np.zeros(self.space.shape, dtype=np.float32)
        grid = world.cells
        np.equal(grid, OBSTACLE, out=obs[0], casting="unsafe")
        np.equal(grid, ROBOT, out=obs[2], casting="unsafe")
        pos = world.positions[i]
        obs[(1, *pos)] = 1.0
        if world.on_grid(i):
            obs[(2, *pos)] = 0.0
        obs[(3, *world.goals[i])] = 1.0
        return obs


class LocalEncoder:
    """Egocentric planes ``(3, 2r+1, 2r+1)``: blocked cells, other robots, own delivery point.

    Cells outside the grid count as blocked. A delivery point outside the
    window is drawn on the window's border, in its direction.
    """

    def __init__(self, world: Warehouse, radius: int):
        if world.pad != radius:
            raise ValueError("the world's cells must be padded by the view radius")
        self.world = world
        self.radius = radius
        side = 2 * radius + 1
        self.space = spaces.Box(0.0, 1.0, (3, side, side), dtype=np.float32)

    def __call__(self, i: int) -> np.ndarray:
        world, p = self.world, self.radius
        r, c = world.positions[i]
        window = world.cells[r : r + 2 * p + 1, c : c + 2 * p + 1]
        obs = np.zeros(self.space.shape, dtype=np.float32)
        np.equal(window, OBSTACLE, out=obs[0], casting="unsafe")
        np.equal(window, ROBOT, out=obs[1], casting="unsafe")
        if world.on_grid(i):
            obs[1, p, p] = 0.0
        gr, gc = world.goals[i]
        obs[2, p + min(max(gr - r, -p), p), p + min(max(gc - c, -p), p)] = 1.0
        return obs


class FlatEncoder:
    """Another encoder's observation as one float32 vector (C order), the input of a default MLP."""

    def __init__(self, inner):
        self.inner = inner
        box = inner.space
        self.space = spaces.Box(float(box.low.min()), float(box.high.max()), (int(np.prod(box.shape)),),
                                dtype=np.float32)

    def __call__(self, i: int) -> np.ndarray:
        return self.inner(i).astype(np.float32).reshape(-1)


class MaskedEncoder:
    """PettingZoo's classic convention: ``{"observation": ..., "action_mask": int8 (4,)}``.

    ``mask(i)`` gives robot ``i``'s mask (1 = the move is not blocked by a wall
    or an obstacle).
    """

    def __init__(self, inner, mask, n_actions: int):
        self.inner, self.mask = inner, mask
        self.space = spaces.Dict({"observation": inner.space,
                                  "action_mask": spaces.Box(0, 1, (n_actions,), dtype=np.int8)})

    def __call__(self, i: int) -> dict:
        return {"observation": self.inner(i), "action_mask": self.mask(i).copy()}


def make_encoder(observation: str, world: Warehouse, radius: int):
    """The encoder for an observation mode name (validated by the config)."""
    if observation == "paper":
        return PaperEncoder(world)
    if observation == "channels":
        return ChannelsEncoder(world)
    return LocalEncoder(world, radius)
