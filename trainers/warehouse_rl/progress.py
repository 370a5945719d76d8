"""Progress bars over robot-steps, whose total is re-estimated as training goes.

Counting episodes gives a wrong time estimate when episode lengths change (a
learner's first episodes are long, wandering ones; later ones are short), so
the bars of ``IndependentLearner.learn`` and of ``warehouse_rl.experiments.pool.run_all``
count robot-steps (the actions of all robots: the sum of the log's ``moves``)
and show the episodes done in their postfix (``ep 340/1000``). Their total is

    steps done + episodes left x the robot-steps per episode of the latest episodes

(the latest :data:`LATEST` episodes of each run), estimated again after every
episode (``learn``) or every poll of the runs' logs (``run_all``), so the time
estimate follows the current episode length. The bar never goes backwards:
the steps it shows never decrease, and its total is never below them.
"""

from __future__ import annotations

from collections import deque

LATEST = 10
"""Episodes whose mean length estimates the length of the episodes left."""


class LatestLengths:
    """The robot-steps of the latest :data:`LATEST` episodes, and what they predict for the episodes left."""

    def __init__(self, window: int = LATEST):
        self._steps: deque[int] = deque(maxlen=window)

    def add(self, steps: int) -> int:
        """Record one episode's robot-steps; returns them."""
        self._steps.append(steps)
        return steps

    def mean(self) -> float | None:
        """The mean robot-steps per episode of the latest episodes; None before the first."""
        return sum(self._steps) / len(self._steps) if self._steps else None

    def left(self, episodes: int) -> float | None:
        """The robot-steps that ``episodes`` more episodes of the latest length take (None: no episode yet)."""
        if episodes <= 0:
            return 0.0
        mean = self.mean()
        return None if mean is None else episodes * mean


class StepBar:
    """A tqdm bar in robot-steps (unit ``"step"``) over ``episodes`` episodes, its total re-estimated.

    Each :meth:`show` sets the steps and episodes done so far and the estimate
    of the steps left (None while unknown: the bar then has no total); see the
    module docstring. ``tqdm_options`` go to ``tqdm`` (``initial``, ``smoothing``).
    ``episodes`` may be lowered on the way (``run_all`` does, for a run that
    stopped early at its target).
    """

    def __init__(self, episodes: int, *, desc: str, disable: bool = False, **tqdm_options):
        from tqdm.auto import tqdm

        self.episodes = episodes
        self.bar = tqdm(total=None if episodes else 0, desc=desc, unit="step", disable=disable, **tqdm_options)

    def show(self, steps_done: int, episodes_done: int, steps_left: float | None, postfix: str = "") -> None:
        """Move the bar to ``steps_done`` (never back) and set its total to ``steps_done + steps_left``."""
        bar = self.bar
        if bar.disable:
            return
        steps_done = max(steps_done, bar.n)
        if steps_left is not None:
            bar.total = steps_done + round(steps_left)
        text = f"ep {episodes_done}/{self.episodes}"
        bar.set_postfix_str(f"{text}, {postfix}" if postfix else text, refresh=False)
        bar.update(steps_done - bar.n)

    def write(self, text: str) -> None:
        """Print a line above the bar."""
        self.bar.write(text)

    def close(self) -> None:
        self.bar.close()

    def __enter__(self) -> StepBar:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
