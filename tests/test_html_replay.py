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
from warehouse_rl.commands.animation import episode_frames
from warehouse_rl.commands.replay_html import write_episode_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def planned_episode(config):
    plan = optimal_plan(config)
    actions = iter(plan.actions)
    env = warehouse_env.env(config, render_mode="rgb_array")
    return episode_frames(env, lambda agent, obs: next(actions), seed=None)


def test_the_page_needs_nothing_from_outside(tmp_path):
    config = warehouse_env.paper_case(5)
    page = write_episode_html(planned_episode(config), tmp_path / "r.html", config=config, title="t").read_text()
    assert not re.search(r"""(src|href)\s*=|https?://|@import|fetch\(""", page)
    for control in ('id="play"', 'id="back"', 'id="next"', 'id="scrub"', "<th>collisions</th>"):
        assert control in page


@pytest.mark.skipif(CHROMIUM is None, reason="needs headless Chromium (apt-get install chromium)")
@pytest.mark.parametrize(("config", "frame"), [
    (warehouse_env.paper_case(5), 7),
    (warehouse_env.WarehouseConfig.from_ascii("A . # . b\n. . . . .\nB . # . a", finished="remove"), 3),
])
def test_a_screenshot_of_the_canvas_is_the_envs_own_frame(tmp_path, config, frame):
    from PIL import Image

    records = planned_episode(config)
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
