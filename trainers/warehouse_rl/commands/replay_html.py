"""An episode as one self-contained HTML file: play, pause, step and scrub, with no server and no network.

The page draws each cycle on a canvas exactly as the env's ``rgb_array``
does (the same cell size, colours and shapes, pixel for pixel: each cycle's
current delivery points and, under lifelong tasks, the delivery pips), with
each robot's return, collisions and deliveries in a table beside the grid. ``#frame=K`` in
the address opens it at cycle ``K``.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

from warehouse_env.render import BACKGROUND, CELL_PIXELS, GRIDLINE, PALETTE, PIP, SHELF, pip_geometry

_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; font: 13px sans-serif; }}
main {{ display: flex; align-items: flex-start; gap: 16px; }}
canvas {{ display: block; }}
table {{ border-collapse: collapse; margin-top: 6px; }}
td, th {{ padding: 2px 8px; text-align: right; border-bottom: 1px solid #ddd; }}
#controls {{ margin: 6px 0; }} #controls input {{ width: 220px; vertical-align: middle; }}
</style></head>
<body><main><canvas id="grid" width="{width}" height="{height}"></canvas>
<div><h3 style="margin: 6px 0">{title}</h3>
<div id="controls"><button id="play">play</button> <button id="back">&lt; step</button>
<button id="next">step &gt;</button><br><input id="scrub" type="range" min="0" max="{last}" value="0">
<span id="label"></span></div>
<table><thead><tr><th>robot</th><th>return</th><th>collisions</th><th>deliveries</th></tr></thead>
<tbody id="robots"></tbody></table></div></main>
<script>
const E = {episode};
const C = E.cell, M = Math.max(Math.floor(C / 8), 1), ctx = document.getElementById("grid").getContext("2d");
const rgb = c => `rgb(${{c[0]}},${{c[1]}},${{c[2]}})`;
let k = 0, timer = null;
function box(x, y, w, h, colour) {{ ctx.fillStyle = rgb(colour); ctx.fillRect(x, y, w, h); }}
function draw() {{
  const f = E.frames[k], W = E.cols * C, H = E.rows * C;
  box(0, 0, W, H, E.background);
  for (let y = 0; y < H; y += C) box(0, y, W, 1, E.gridline);
  for (let x = 0; x < W; x += C) box(x, 0, 1, H, E.gridline);
  for (const [r, c] of E.obstacles) box(c * C + 1, r * C + 1, C - 1, C - 1, E.shelf);
  f.goals.forEach(([r, c], i) => {{
    if (f.done[i]) return;
    const y = r * C, x = c * C, colour = E.palette[i % E.palette.length], side = C - 2 * M + 1;
    box(x + M, y + M, M, side, colour); box(x + C - 2 * M + 1, y + M, M, side, colour);
    box(x + M, y + M, side, M, colour); box(x + M, y + C - 2 * M + 1, side, M, colour);
  }});
  f.position.forEach(([r, c], i) => {{
    if (!f.on_grid[i]) return;
    const inset = f.done[i] ? 3 * M : 2 * M, side = C - 2 * inset + 1;
    const y0 = r * C + inset, x0 = c * C + inset, [pip, pitch, perRow] = E.pip;
    box(x0, y0, side, side, E.palette[i % E.palette.length]);
    if (E.lifelong) for (let n = 0; n < Math.min(f.deliveries[i], perRow * perRow); n++)
      box(x0 + 1 + pitch * (n % perRow), y0 + 1 + pitch * (perRow - 1 - Math.floor(n / perRow)), pip, pip, E.pipColour);
  }});
  document.getElementById("robots").innerHTML = E.agents.map((a, i) =>
    `<tr><td style="color:${{rgb(E.palette[i % E.palette.length])}}">${{a}}</td><td>${{f.return[i].toFixed(2)}}</td>` +
    `<td>${{f.collisions[i]}}</td><td>${{f.deliveries[i]}}</td></tr>`).join("");
  document.getElementById("label").textContent = `cycle ${{f.cycle}} of ${{E.frames[E.frames.length - 1].cycle}}`;
  document.getElementById("scrub").value = k;
}}
function go(to) {{ k = Math.max(0, Math.min(E.frames.length - 1, to)); draw(); }}
function pause() {{ clearInterval(timer); timer = null; document.getElementById("play").textContent = "play"; }}
document.getElementById("play").onclick = () => {{
  if (timer) return pause();
  if (k === E.frames.length - 1) go(0);
  document.getElementById("play").textContent = "pause";
  timer = setInterval(() => k === E.frames.length - 1 ? pause() : go(k + 1), {frame_ms});
}};
document.getElementById("back").onclick = () => {{ pause(); go(k - 1); }};
document.getElementById("next").onclick = () => {{ pause(); go(k + 1); }};
document.getElementById("scrub").oninput = e => {{ pause(); go(Number(e.target.value)); }};
const start = /frame=(\\d+)/.exec(location.hash);
go(start ? Number(start[1]) : 0);
</script></body></html>
"""


def write_episode_html(records: list[dict], path: Path, *, config, title: str, frame_ms: int = 400) -> Path:
    """Write :func:`~warehouse_rl.commands.animation.episode_frames`' records as a self-contained HTML replay."""
    from warehouse_rl.files import write_text

    episode = {
        "rows": config.rows, "cols": config.cols, "cell": CELL_PIXELS, "agents": list(config.agents),
        "obstacles": [list(cell) for cell in config.obstacles], "lifelong": config.lifelong,
        "pip": list(pip_geometry(CELL_PIXELS)), "pipColour": list(PIP),
        "background": list(BACKGROUND), "gridline": list(GRIDLINE), "shelf": list(SHELF),
        "palette": PALETTE.tolist(),
        "frames": [{"cycle": r["cycle"], "position": [list(map(int, p)) for p in r["position"]],
                    "return": [round(float(x), 6) for x in r["return"]], "collisions": list(map(int, r["collisions"])),
                    "goals": [list(map(int, g)) for g in r["goals"]], "deliveries": list(map(int, r["deliveries"])),
                    "done": r["done"], "on_grid": r["on_grid"]} for r in records],
    }
    page = _PAGE.format(title=html.escape(title), width=config.cols * CELL_PIXELS, height=config.rows * CELL_PIXELS,
                        last=len(records) - 1, episode=json.dumps(episode, separators=(",", ":")), frame_ms=frame_ms)
    write_text(path, page)
    return path
