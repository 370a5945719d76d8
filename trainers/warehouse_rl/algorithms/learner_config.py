"""The report's Table II parameters that both independent learners share (:class:`LearnerConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from warehouse_env.validation import check_dataclass, setting


@dataclass(frozen=True, kw_only=True)
class LearnerConfig:
    """The report's Table II parameters that both independent learners share.

    Every field is a :func:`warehouse_env.validation.setting`: its meaning and
    its range live in the field's metadata, and :func:`check_dataclass` checks
    them all (the command line's options and help come from the same place).
    """

    epsilon_start: float = setting(0.9, "Initial exploration rate (Table II).", low=0.0, high=1.0)
    epsilon_decay: float = setting(0.995, """Multiplied into an agent's epsilon after each of its steps
        (Table II), or after each episode under ``epsilon_per="episode"``.""", low=0.0, high=1.0)
    epsilon_min: float = setting(0.01, "Floor of the exploration rate (Table II).", low=0.0, high=1.0)
    alpha: float = setting(0.001, "Learning rate (Table II): the Q-table step size, or the optimiser's "
                           "learning rate.", low=0.0, high=math.inf)
    gamma: float = setting(0.9, "Discount factor (Table II).", low=0.0, high=1.0)
    epsilon_per: Literal["step", "episode"] = setting("step", """When epsilon decays: ``"step"``, after each
        of the agent's moves (the report's text); ``"episode"``, once at the end of every episode (a
        reading of the report's Algorithm 1, which places no decay in the loop).""")
    greedy_after: int = setting(0, """0: explore all through training. N > 0: after N training episodes
        every action is greedy, whatever epsilon is (a reading of the report's last-100 figures, which
        show no exploratory move).""", minimum=0)

    def __post_init__(self):
        check_dataclass(self)
        if self.alpha == 0.0:
            raise ValueError("alpha must be > 0 (a learning rate of 0 learns nothing), got 0")
        if self.epsilon_min > self.epsilon_start:
            raise ValueError(
                f"epsilon_min={self.epsilon_min} is above epsilon_start={self.epsilon_start}; "
                "the floor must not exceed the initial exploration rate"
            )
