"""Progress bars in robot-steps: the total follows the latest episode length, and the bar never goes back."""

from __future__ import annotations

import os

import pytest
import tqdm.auto

from warehouse_env import paper_case
from warehouse_rl.algorithms.tabular_q import QConfig, QLearner
from warehouse_rl.common import EpisodeLog, EpisodeStats
from warehouse_rl.experiments.pool import LoggedSteps, steps_left
from warehouse_rl.experiments.runner import RunSpec
from warehouse_rl.progress import StepBar


@pytest.fixture
def shown(monkeypatch):
    """Every ``(n, total, postfix)`` that a bar showed after an update."""
    seen = []

    class Recording(tqdm.auto.tqdm):
        def update(self, n=1):
            result = super().update(n)
            seen.append((self.n, self.total, self.postfix))
            return result

    monkeypatch.setattr(tqdm.auto, "tqdm", Recording)
    return seen


class LongThenShort(QLearner):
    """A learner whose episodes take 40 robot-steps, then 4 (as when a learner has found its way)."""

    def _episode(self, seed):
        stats = EpisodeStats(self.agents)
        for _ in range(40 if self.episodes_done < 5 else 4):
            stats.acted(self.agents[0])
        return stats


def test_learn_counts_robot_steps_and_the_total_shrinks_with_the_episodes(shown):
    import warehouse_env

    LongThenShort(warehouse_env.env(paper_case(2)), QConfig(), seed=0).learn(20, progress=True)
    steps = [n for n, _, _ in shown]
    totals = [total for _, total, _ in shown]
    assert steps == [40 * k for k in range(1, 6)] + [200 + 4 * k for k in range(1, 16)]
    assert totals[:5] == [800] * 5  # 40 per episode so far: 20 x 40
    # after the switch the mean of the latest 10 episodes falls, and with it the estimate of the rest
    assert all(a > b for a, b in zip(totals[4:15], totals[5:15]))
    assert totals[14] == 200 + 40 + 4 * 5  # the latest 10 episodes are all short: 4 x the 5 left
    assert totals[-1] == steps[-1] == 260
    assert shown[9][2].startswith("ep 10/20, mean_return=")
    assert shown[-1][2].startswith("ep 20/20")


def test_the_bar_never_goes_back(shown):
    bar = StepBar(4, desc="test")
    bar.show(100, 1, 300.0)
    bar.show(60, 1, 300.0)  # fewer steps than shown (a resumed run's log was cut back)
    bar.show(150, 2, 50.0)
    bar.close()
    assert [(n, total) for n, total, _ in shown] == [(100, 400), (100, 400), (150, 200)]


def _spec(tmp_path, episodes=10):
    return RunSpec("q", paper_case(2), QConfig(), seed=0, episodes=episodes, out=tmp_path)


def _log(path, lengths, robots=2, append=False):
    """Episodes whose moves add up to ``lengths`` (split over the robots)."""
    start = 0
    if append:
        start = (sum(1 for _ in path.open()) - 1) // robots
    with EpisodeLog(path, append=append) as log:
        for k, steps in enumerate(lengths):
            log.write([{"episode": start + k, "agent": f"robot_{r}", "return": 0.0, "moves": steps // robots,
                        "collisions": 0, "delivered": 1, "truncated": 0} for r in range(robots)])


def test_logged_steps_read_the_log_as_it_grows(tmp_path):
    spec = _spec(tmp_path)
    run = LoggedSteps(spec)
    run.read()
    assert (run.episodes, run.steps) == (0, 0)
    _log(spec.log, [40, 40])
    with spec.log.open("ab") as f:
        f.write(b"2,robot_0,0.0,20,0,1,0\r\n2,robot_1,0.")  # an episode half written
    run.read()
    assert (run.episodes, run.steps, run.latest.mean()) == (2, 80, 40)
    with spec.log.open("ab") as f:
        f.write(b"0,10,0,1,0\r\n")
    run.read()
    assert (run.episodes, run.steps) == (3, 110)
    assert steps_left([run]) == 7 * (110 / 3)


def test_logged_steps_start_again_when_the_log_is_replaced(tmp_path):
    spec = _spec(tmp_path)
    run = LoggedSteps(spec)
    _log(spec.log, [40, 40, 40])
    run.read()
    replaced = tmp_path / "cut.csv"
    _log(replaced, [40, 8])
    os.replace(replaced, spec.log)  # trim_log's atomic rewrite
    run.read()
    assert (run.episodes, run.steps) == (2, 48)


def test_a_run_not_started_is_estimated_from_the_others_per_robot(tmp_path):
    started, waiting = LoggedSteps(_spec(tmp_path / "a")), LoggedSteps(_spec(tmp_path / "b", episodes=4))
    assert steps_left([started, waiting]) is None
    (tmp_path / "a").mkdir()
    _log(started.path, [20, 10])
    started.read()
    waiting.read()
    per_robot = 15 / 2
    assert steps_left([started, waiting]) == 8 * 15 + 4 * per_robot * 2
    started.finish()  # stopped early at its target: nothing left
    assert steps_left([started, waiting]) == 4 * per_robot * 2
