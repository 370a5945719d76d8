"""An episode as an animated GIF: one frame per cycle, robots labelled, collisions marked.

Each frame is the env's own ``rgb_array`` image (shelves dark, each robot a
square in its colour, its pending delivery point a hollow square in the same
colour), with the robot's index written on it (``0`` is ``robot_0``), a red
outline around a robot whose move was blocked in that cycle, and a caption
with the cycle and each robot's return so far (and, under lifelong tasks,
its deliveries so far). Pillow (which matplotlib
brings) draws and writes it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

FRAME_MS = 400
"""Display time of one cycle."""
_CAPTION = 18
"""Pixels of the caption strip above the grid."""


def _pillow():
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        raise ValueError('writing a GIF needs Pillow: pip install "warehouse-env[train]" (matplotlib brings it) '
                         "or pip install pillow") from None
    return Image, ImageDraw


def episode_frames(env, choose: Callable[[str, object], int], seed: int | None) -> list[dict]:
    """Play one AEC episode of ``env`` (made with ``render_mode="rgb_array"``) with ``choose(agent, obs)``.

    One record at the start and one after each cycle: ``frame`` (the env's image),
    ``cycle``, ``lifelong`` (the env's tasks are lifelong), and per robot
    ``position``, ``goals`` (its current delivery point), ``deliveries``,
    ``return``, ``collisions``, ``done``, ``on_grid`` and ``blocked`` (its move
    in the cycle just played was blocked).
    """
    env.reset(seed=seed)
    world = env.unwrapped.world
    records: list[dict] = []

    def snapshot(previous: list[int] | None) -> None:
        collisions = list(world.collisions)
        records.append({
            "frame": env.render(), "cycle": env.unwrapped.cycle, "lifelong": world.lifelong,
            "position": list(world.positions), "goals": list(world.goals), "deliveries": list(world.deliveries),
            "return": list(world.returns), "done": [bool(d) for d in world.done],
            "on_grid": [bool(world.on_grid(i)) for i in range(len(world.done))],
            "blocked": [previous is not None and c > p for c, p in zip(collisions, previous or collisions)],
            "collisions": collisions,
        })

    snapshot(None)
    cycle = 0
    for agent in env.agent_iter():
        if env.unwrapped.cycle != cycle:
            cycle = env.unwrapped.cycle
            snapshot(records[-1]["collisions"])
        observation, _, termination, truncation, _ = env.last()
        env.step(None if termination or truncation else choose(agent, observation))
    if records[-1]["cycle"] != env.unwrapped.cycle:
        snapshot(records[-1]["collisions"])
    return records


def write_episode_gif(records: list[dict], path: Path, agents: list[str]) -> Path:
    """Write :func:`episode_frames`' records to ``path`` as an animated GIF (atomically)."""
    from warehouse_env.render import CELL_PIXELS as cell
    from warehouse_rl.files import atomic_file

    image_cls, draw_cls = _pillow()
    images = []
    for record in records:
        frame = record["frame"]
        canvas = np.full((frame.shape[0] + _CAPTION, frame.shape[1], 3), 255, dtype=np.uint8)
        canvas[_CAPTION:] = frame
        image = image_cls.fromarray(canvas)
        draw = draw_cls.Draw(image)
        returns = ", ".join(f"{r:.1f}" for r in record["return"])
        caption = f"cycle {record['cycle']}  returns {returns}"
        if record["lifelong"]:
            caption += "  deliveries " + ", ".join(map(str, record["deliveries"]))
        draw.text((3, 3), caption, fill=(0, 0, 0))
        for i, (r, c) in enumerate(record["position"]):
            x, y = c * cell, _CAPTION + r * cell
            if record["blocked"][i]:
                draw.rectangle((x + 1, y + 1, x + cell - 2, y + cell - 2), outline=(220, 0, 0), width=3)
            draw.text((x + cell // 2 - 3, y + cell // 2 - 6), agents[i].rsplit("_", 1)[-1], fill=(255, 255, 255))
        images.append(image.convert("P", palette=image_cls.Palette.ADAPTIVE))
    with atomic_file(path) as f:
        images[0].save(f, format="GIF", save_all=True, append_images=images[1:], duration=FRAME_MS, loop=0)
    return path

