"""How a shared-policy learner drives SB3's ``learn``: the learning-rate schedule and the per-step monitor."""

from __future__ import annotations

import numpy as np

from warehouse_rl.common import EpisodeLog


class Anneal:
    """Learning-rate schedule: ``start`` times the budget's remaining fraction (or constant).

    SB3 measures the remaining fraction in timesteps; with an episode budget
    the training monitor sets :attr:`remaining` instead.
    """

    def __init__(self, start: float, anneal: bool):
        self.start, self.anneal = float(start), bool(anneal)
        self.remaining: float | None = None

    def __call__(self, progress_remaining: float) -> float:
        if not self.anneal:
            return self.start
        return self.start * (progress_remaining if self.remaining is None else self.remaining)


class TrainingMonitor:
    """Called by SB3 after every VecEnv step: logs finished episodes, updates the bar, stops at the budget."""

    def __init__(self, learner, log: EpisodeLog | None, bar, episodes: int | None,
                 callback=None):
        self.learner, self.log, self.bar, self.episodes, self.callback = learner, log, bar, episodes, callback
        self.stopped = False
        self.count = 0
        self.recent: list[float] = []

    def __call__(self, _locals: dict, _globals: dict) -> bool:
        learner, venv = self.learner, self.learner.venv
        finished, venv.finished = venv.finished, []
        if self.episodes is not None:
            finished = finished[: self.episodes - self.count]
        for records in finished:
            rows = [record.row(learner.episodes_done) for record in records]
            if self.log is not None:
                self.log.write(rows)
            learner.episodes_done += 1
            self.count += 1
            self.recent = (self.recent + [r["return"] for r in rows])[-100 * venv.n_robots:]
            if self.callback is not None and self.callback(learner):
                self.stopped = True
                break
        if self.episodes is not None:
            learner.schedule.remaining = max(0.0, 1.0 - self.count / self.episodes)
        if self.bar is not None:
            self.bar.update(venv.num_envs if self.episodes is None else len(finished))
            if finished and self.recent:
                self.bar.set_postfix(mean_return=f"{np.mean(self.recent):.2f}", refresh=False)
        return not self.stopped and (self.episodes is None or self.count < self.episodes)
