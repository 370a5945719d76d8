"""PettingZoo's own conformance checks on the warehouse, over presets and options.

The option grid is not the full cross product: every paper preset with the
defaults, then each option on the report's case 5 and on a non-square map,
some in pairs. ``num_cycles`` stays small; the checks play random actions, and
the small ``max_cycles`` of some configs makes episodes end (by truncation,
and on the small map by delivery) inside the checks.

``pettingzoo.test.parallel_seed_test`` only checks one step in 1.27.0, so the
parallel form's determinism is checked with ``seed_test`` on
``parallel_to_aec(parallel_env())``. Never import the bare name
``test_save_obs`` here: pytest would collect it as a test.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace

import pettingzoo
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test, seed_test, state_test
from pettingzoo.utils import aec_to_parallel, parallel_to_aec

import warehouse_env
from warehouse_env import WarehouseConfig, paper_case

NUM_CYCLES = 150

# PettingZoo's checks report soft problems (dtypes, all-zero observations,
# missing agents in a step's dicts) as UserWarnings: here they fail the test.
pytestmark = pytest.mark.filterwarnings("error::UserWarning")

NONSQUARE_MAP = """
A . . # . . C
. # . . . # b
. . . B . . .
c # . . . # a
"""
"""4 x 7, three robots, obstacles in both directions."""


def nonsquare(**fields) -> WarehouseConfig:
    """The non-square map with its delivery points, episodes cut at 40 cycles."""
    return WarehouseConfig.from_ascii(NONSQUARE_MAP, **{"max_cycles": 40, **fields})


CONFIGS = {
    **{f"case{k}": paper_case(k) for k in range(1, 6)},
    "case5-remove": paper_case(5, finished="remove", max_cycles=50),
    "case5-fixed": paper_case(5, fixed_agents=True, max_cycles=50),
    "case5-mask": paper_case(5, action_mask=True),
    "case5-channels": paper_case(5, observation="channels"),
    "case5-local": paper_case(5, observation="local", view_radius=3),
    "nonsquare": nonsquare(),
    "nonsquare-channels-remove": nonsquare(observation="channels", finished="remove"),
    "nonsquare-local-fixed": nonsquare(observation="local", view_radius=1, fixed_agents=True),
    "nonsquare-remove-fixed-mask": nonsquare(finished="remove", fixed_agents=True, action_mask=True),
    "nonsquare-mask": nonsquare(action_mask=True),
    "case5-flat": paper_case(5, flatten=True),
    "nonsquare-local-flat-fixed": nonsquare(observation="local", flatten=True, fixed_agents=True),
    "case5-mask-in-observation": paper_case(5, mask_in_observation=True, max_cycles=50),
    "nonsquare-flat-channels-mask-in-observation-remove": nonsquare(
        observation="channels", flatten=True, mask_in_observation=True, finished="remove"),
    "nonsquare-random-maps": nonsquare(random_maps=0.2),
    "nonsquare-shaping": nonsquare(reward_closer=0.5),
}
config_params = pytest.mark.parametrize("config", list(CONFIGS.values()), ids=list(CONFIGS))


@config_params
def test_api(config):
    api_test(warehouse_env.env(config), num_cycles=NUM_CYCLES)


@config_params
def test_parallel_api(config):
    parallel_api_test(warehouse_env.parallel_env(config), num_cycles=NUM_CYCLES)


@config_params
def test_aec_to_parallel_accepts_the_aec_env(config):
    """Robots arriving mid-cycle are flagged at the end of the cycle, which aec_to_parallel needs."""
    parallel_api_test(aec_to_parallel(warehouse_env.env(config)), num_cycles=NUM_CYCLES)


@config_params
def test_seed_aec(config):
    seed_test(functools.partial(warehouse_env.env, config), num_cycles=NUM_CYCLES)


@config_params
def test_seed_parallel(config):
    seed_test(lambda: parallel_to_aec(warehouse_env.parallel_env(config)), num_cycles=NUM_CYCLES)


@config_params
def test_state(config):
    state_test(warehouse_env.env(config), warehouse_env.parallel_env(config), num_cycles=20)


@pytest.mark.parametrize(
    "config",
    [paper_case(k, **fields) for k in range(1, 6) for fields in ({}, {"fixed_agents": True})],
    ids=[f"case{k}{suffix}" for k in range(1, 6) for suffix in ("", "-fixed")],
)
def test_max_cycles(config):
    """The presets' goals are far enough (18 moves) that no robot finishes within 4 cycles."""
    module = SimpleNamespace(
        env=functools.partial(warehouse_env.env, config),
        parallel_env=functools.partial(warehouse_env.parallel_env, config),
    )
    max_cycles_test(module)


@pytest.mark.parametrize(
    "config",
    [paper_case(5), nonsquare(finished="remove", observation="local")],
    ids=["case5", "nonsquare-remove-local"],
)
def test_render(config, monkeypatch):
    """Each mode, "human" first (a window at render_fps, so this test takes a few seconds)."""
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    render_test(functools.partial(warehouse_env.env, config))


def test_registered_aec_env():
    env = pettingzoo.make("aec", "warehouse/Warehouse-v0", config=paper_case(2), max_cycles=7)
    assert isinstance(env, warehouse_env.WarehouseEnv)
    assert env.possible_agents == ["robot_0", "robot_1"] and env.max_cycles == 7
    api_test(env, num_cycles=20)


def test_registered_parallel_env():
    env = pettingzoo.make("parallel", "warehouse/Warehouse-v0", observation="channels")
    assert isinstance(env, warehouse_env.WarehouseParallelEnv)
    assert env.possible_agents == [f"robot_{i}" for i in range(4)]
    assert env.observation_space("robot_0").shape == (4, 10, 10)
    parallel_api_test(env, num_cycles=20)
