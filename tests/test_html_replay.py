"""The HTML replay: one self-contained file whose canvas shows, pixel for pixel, the env's own frame.

The screenshot test needs headless Chromium (Debian's ``chromium`` package,
which CI installs); without it that test is skipped.
"""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

import warehouse_env
from warehouse_env.planning import optimal_plan
from warehouse_rl.commands.animation import episode_frames, write_episode_gif
from warehouse_rl.commands.replay_html import write_episode_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


LIFELONG = warehouse_env.WarehouseConfig.from_ascii(
    "A . . . .\n. . # . .\n. . . . a\nB . . b .", tasks="lifelong", wait_action=True, observation="channels",
    max_cycles=40)


def planned_episode(config):
    """The optimal plan's episode; under lifelong tasks (no planner) random moves and waits, seeded."""
    if config.lifelong:
        rng = np.random.default_rng(0)
        choose = lambda agent, obs: int(rng.integers(config.n_actions))  # noqa: E731
    else:
        actions = iter(optimal_plan(config).actions)
        choose = lambda agent, obs: next(actions)  # noqa: E731
    return episode_frames(warehouse_env.env(config, render_mode="rgb_array"), choose, seed=0)


def test_the_page_needs_nothing_from_outside(tmp_path):
    config = warehouse_env.paper_case(5)
    page = write_episode_html(planned_episode(config), tmp_path / "r.html", config=config, title="t").read_text()
    assert not re.search(r"""(src|href)\s*=|https?://|@import|fetch\(""", page)
    for control in ('id="play"', 'id="back"', 'id="next"', 'id="scrub"', "<th>collisions</th>", "<th>deliveries</th>"):
        assert control in page


def test_lifelong_records_carry_each_frames_delivery_points_and_deliveries():
    records = planned_episode(LIFELONG)
    assert len(records) == 41 and all(r["lifelong"] for r in records)
    assert records[0]["goals"] == list(LIFELONG.goals) and records[0]["deliveries"] == [0, 0]
    assert sum(records[-1]["deliveries"]) > 0 and records[-1]["goals"] != records[0]["goals"]



def test_the_gif_caption_counts_deliveries_under_lifelong_tasks(tmp_path, monkeypatch):
    from PIL import Image, ImageDraw

    captions = []
    text = ImageDraw.ImageDraw.text
    monkeypatch.setattr(ImageDraw.ImageDraw, "text", lambda self, xy, s, **kw: (captions.append(s), text(self, xy, s, **kw)))
    records = planned_episode(LIFELONG)
    write_episode_gif(records, tmp_path / "e.gif", list(LIFELONG.agents))
    last = records[-1]["deliveries"]
    assert f"deliveries {last[0]}, {last[1]}" in [c for c in captions if c.startswith("cycle 40 ")][0]
    assert Image.open(tmp_path / "e.gif").n_frames == len(records)
    captions.clear()
    one_shot = warehouse_env.paper_case(5)
    write_episode_gif(planned_episode(one_shot), tmp_path / "p.gif", list(one_shot.agents))
    assert not any("deliveries" in c for c in captions)


@pytest.mark.skipif(CHROMIUM is None, reason="needs headless Chromium (apt-get install chromium)")
@pytest.mark.parametrize(("config", "frame"), [
    (warehouse_env.paper_case(5), 7),
    (warehouse_env.WarehouseConfig.from_ascii("A . # . b\n. . . . .\nB . # . a", finished="remove"), 3),
    (LIFELONG, None),
])
def test_a_screenshot_of_the_canvas_is_the_envs_own_frame(tmp_path, config, frame):
    from PIL import Image

    records = planned_episode(config)
    if frame is None:  # the first frame after the most deliveries, so that goals and pips have changed
        frame = int(np.argmax([sum(r["deliveries"]) for r in records]))
    page = write_episode_html(records, tmp_path / "replay.html", config=config, title="replay")
    shot = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--force-device-scale-factor=1", "--window-size=900,600", f"--screenshot={shot}",
                    f"{page.as_uri()}#frame={frame}"], check=True, capture_output=True, timeout=120)
    expected = records[frame]["frame"]
    shown = np.asarray(Image.open(shot).convert("RGB"))[: expected.shape[0], : expected.shape[1]]
    assert shown.shape == expected.shape
    assert np.array_equal(shown, expected), f"{np.count_nonzero((shown != expected).any(axis=2))} pixels differ"
    assert not np.array_equal(records[frame]["frame"], records[0]["frame"]), "the robots have moved by then"
