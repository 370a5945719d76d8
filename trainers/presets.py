"""Named learner settings: ``"paper"`` (the report's Table II) and ``"tuned"``.

A preset is a mapping of config fields over the config's defaults; the
defaults are the report's values, so ``"paper"`` is empty. ``"tuned"`` holds
the settings measured to learn the report's five cases well (the commands and
figures are in ``docs/trainers.md``).
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

from trainers.registry import learner_class

PRESETS = MappingProxyType({
    "paper": MappingProxyType({"q": MappingProxyType({}), "dqn": MappingProxyType({}),
                               "ppo-shared": MappingProxyType({}), "dqn-shared": MappingProxyType({})}),
    "tuned": MappingProxyType({
        "q": MappingProxyType({"alpha": 0.5, "gamma": 0.95, "init": "zeros", "epsilon_decay": 0.999,
                               "epsilon_min": 0.0}),
        "dqn": MappingProxyType({"gamma": 0.99, "hidden": 64, "target_sync": 500, "epsilon_min": 0.001}),
        "ppo-shared": MappingProxyType({}), "dqn-shared": MappingProxyType({}),
    }),
})
"""Preset name -> algorithm -> config fields that differ from the defaults."""


def preset_options(preset: str, algorithm: str) -> dict:
    """The config fields the named preset sets for ``algorithm``."""
    learner_class(algorithm)
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}: choose one of {', '.join(map(repr, PRESETS))}")
    if algorithm not in PRESETS[preset]:
        raise ValueError(f"preset {preset!r} has no settings for algorithm {algorithm!r}")
    return dict(PRESETS[preset][algorithm])


def learner_config(preset: str, algorithm: str, **overrides):
    """The learner config of ``algorithm`` under the named preset, with ``overrides`` on top."""
    config_cls = learner_class(algorithm).Config
    return dataclasses.replace(config_cls(**preset_options(preset, algorithm)), **overrides)
