"""Named learner settings: ``"paper"`` (the report's Table II as printed), ``"report"`` and ``"tuned"``.

A preset is a mapping of config fields over the config's defaults; the
defaults are the report's values, so ``"paper"`` is empty. ``"report"`` is
the reading of Table II and the report's text that comes closest to its
Table IV in the fidelity study (``benchmarks/fidelity.py``). ``"tuned"`` holds the settings
measured to learn the report's five cases well (the commands and figures are
in ``docs/results.md``). A preset may also name the env's
observation mode an algorithm trains on (:data:`OBSERVATIONS`): under
``"tuned"`` independent Q-learning sees the egocentric ``"local"`` window and
independent DQN the one-hot ``"channels"`` planes.
"""

from __future__ import annotations

import dataclasses
from types import MappingProxyType

from warehouse_rl.experiments.registry import learner_class

PRESETS = MappingProxyType({
    "paper": MappingProxyType({"q": MappingProxyType({}), "dqn": MappingProxyType({}),
                               "ppo-shared": MappingProxyType({}), "dqn-shared": MappingProxyType({})}),
    "report": MappingProxyType({
        "q": MappingProxyType({"alpha": 0.1, "epsilon_per": "episode", "greedy_after": 900}),
        "dqn": MappingProxyType({}),
        "ppo-shared": MappingProxyType({}), "dqn-shared": MappingProxyType({}),
    }),
    "tuned": MappingProxyType({
        "q": MappingProxyType({"alpha": 0.3, "gamma": 0.95, "init": "zeros", "epsilon_decay": 0.9998,
                               "epsilon_min": 0.0, "greedy_after": 900}),
        "dqn": MappingProxyType({"epsilon_decay": 0.9995, "epsilon_min": 0.001, "combined_replay": True}),
        "ppo-shared": MappingProxyType({}), "dqn-shared": MappingProxyType({}),
    }),
})
"""Preset name -> algorithm -> config fields that differ from the defaults."""

PRESET_DOCS = MappingProxyType({
    "paper": "the report's Table II as printed",
    "report": "the reading of it that comes closest to the report's Table IV",
    "tuned": "ours, measured to learn the five cases well",
})
"""What each preset is, in the words of the ``--preset`` help."""

OBSERVATIONS = MappingProxyType({
    "paper": MappingProxyType({}),
    "report": MappingProxyType({}),
    "tuned": MappingProxyType({"q": "local", "dqn": "channels"}),
})
"""Preset name -> algorithm -> the env's observation mode it trains on when none is given
(``"paper"``, the report's grid, where the preset names none). The shared-policy
learners always switch the env to ``"channels"`` themselves."""


def preset_help() -> str:
    """The ``--preset`` help: each preset and what it is."""
    return "learner settings: " + "; ".join(f"{name}, {PRESET_DOCS[name]}" for name in PRESETS)


def observation_defaults() -> str:
    """The observation each preset gives each algorithm, as ``--observation``'s help says it."""
    named = [f"{algorithm} {mode} under --preset {preset}"
             for preset, modes in OBSERVATIONS.items() for algorithm, mode in modes.items()]
    return "the --preset's: paper" + (f", except {', '.join(named)}" if named else "")


def preset_observation(preset: str, algorithm: str, observation: str | None = None) -> str:
    """``observation`` if given, else the one the named preset trains ``algorithm`` on."""
    if observation is not None:
        return observation
    preset_options(preset, algorithm)
    return OBSERVATIONS[preset].get(algorithm, "paper")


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
