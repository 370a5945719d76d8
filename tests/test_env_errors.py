"""Bad input fails early with a message that says what was wrong and how to fix it.

Config errors must be raised before any world is built (the ``Warehouse`` of
``warehouse_env.core`` is never constructed); step errors must leave the
episode exactly as it was, so the same env can go on with a valid action.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

import warehouse_env
from warehouse_env import WarehouseConfig, paper_case
from warehouse_env.core import Warehouse

MAP = "A . .\n. B .\n. a b"
"""3 x 3: robot_0 at (0, 0) delivers to (2, 1), robot_1 at (1, 1) to (2, 2)."""


@pytest.fixture
def worlds_built(monkeypatch):
    """Counts the ``Warehouse`` objects built while a test runs."""
    built = []
    original = Warehouse.__init__

    def counting_init(self, *args, **kwargs):
        built.append(self)
        original(self, *args, **kwargs)

    monkeypatch.setattr(Warehouse, "__init__", counting_init)
    return built


# --- configuration -------------------------------------------------------------------------------

CONFIG_ERRORS = [
    # name, build the config, exception, message fragment
    ("spawn on an obstacle", lambda: WarehouseConfig(rows=1, cols=3, obstacles=[(0, 0)], spawns=[(0, 0)], goals=[(0, 2)]),
     ValueError, r"spawns\[0\] = \(0, 0\) is on an obstacle; move it or remove the obstacle"),
    ("delivery point on an obstacle", lambda: WarehouseConfig.from_ascii("A . #", goals=[(0, 2)]),
     ValueError, r"goals\[0\] = \(0, 2\) is on an obstacle"),
    ("spawn off the grid", lambda: WarehouseConfig(rows=2, cols=3, obstacles=[], spawns=[(2, 0)], goals=[(0, 0)]),
     ValueError, r"spawns\[0\] = \(2, 0\) is off the 2x3 grid"),
    ("negative coordinate", lambda: WarehouseConfig(rows=2, cols=3, obstacles=[], spawns=[(0, -1)], goals=[(0, 0)]),
     ValueError, r"off the 2x3 grid"),
    ("two robots on one spawn",
     lambda: WarehouseConfig(rows=2, cols=3, obstacles=[], spawns=[(0, 0), (0, 0)], goals=[(1, 1), (1, 2)]),
     ValueError, r"spawns\[0\] and spawns\[1\] are both \(0, 0\): two robots cannot share a spawn; give each robot its own"),
    ("two robots on one delivery point",
     lambda: WarehouseConfig.from_ascii("A B .", goals=[(0, 2), (0, 2)]),
     ValueError, r"goals\[0\] and goals\[1\] are both \(0, 2\)"),
    ("unreachable delivery point", lambda: WarehouseConfig.from_ascii("A # a\n. # ."),
     ValueError, r"robot_0's delivery point \(0, 2\) cannot be reached"),
    ("spawn on its own delivery point", lambda: WarehouseConfig.from_ascii("A .", goals=[(0, 0)]),
     ValueError, r"robot_0 spawns on its own delivery point"),
    ("one goal too few", lambda: WarehouseConfig.from_ascii("A B .", goals=[(0, 2)]),
     ValueError, r"2 spawns but 1 goals"),
    ("no robots", lambda: WarehouseConfig(rows=2, cols=2, obstacles=[], spawns=[], goals=[]),
     ValueError, r"at least one robot"),
    ("ragged ASCII row", lambda: WarehouseConfig.from_ascii("A . .\n. .\n. . a"),
     ValueError, r"row 1 has 2 cells but row 0 has 3"),
    ("unknown ASCII character", lambda: WarehouseConfig.from_ascii("A . .\n. ? a"),
     ValueError, r"row 1, column 1: unknown character '\?'"),
    ("repeated ASCII spawn", lambda: WarehouseConfig.from_ascii("A . A\n. . a"),
     ValueError, r"row 0, column 2: letter 'A' appears twice"),
    ("spawn letters with a gap", lambda: WarehouseConfig.from_ascii("A . C\na . c"),
     ValueError, r"letters AB in order, got AC"),
    ("delivery point without robot", lambda: WarehouseConfig.from_ascii("A . b\n. . a"),
     ValueError, r"\['b'\] have no robot"),
    ("map without delivery points", lambda: WarehouseConfig.from_ascii("A . ."),
     ValueError, r"marks no delivery points"),
    ("delivery points twice", lambda: WarehouseConfig.from_ascii("A . a", goals=[(0, 1)]),
     ValueError, r"goals= was given too"),
    ("empty ASCII map", lambda: WarehouseConfig.from_ascii("\n  \n"), ValueError, r"the ASCII map is empty"),
    ("unknown observation mode", lambda: WarehouseConfig(observation="pixels"),
     ValueError, r"unknown observation 'pixels': choose one of 'paper', 'channels', 'local'"),
    ("unknown finished option", lambda: WarehouseConfig(finished="vanish"),
     ValueError, r"unknown finished 'vanish': choose one of 'park', 'remove'"),
    ("unknown render mode", lambda: WarehouseConfig(render_mode="svg"), ValueError, r"unknown render_mode 'svg'"),
    ("unknown field name", lambda: WarehouseConfig(max_steps=10),
     TypeError, r"unknown warehouse option\(s\) \['max_steps'\]; the options are the WarehouseConfig fields: .*max_cycles"),
    ("unknown field in from_ascii", lambda: WarehouseConfig.from_ascii(MAP, max_steps=10),
     TypeError, r"unknown warehouse option\(s\) \['max_steps'\]; the options are the WarehouseConfig fields: "),
    ("unknown field in paper_case", lambda: paper_case(2, max_step=10), TypeError, r"unknown warehouse option\(s\) \['max_step'\]"),
    ("unknown field in random", lambda: WarehouseConfig.random(4, 4, 1, seed=0, obs="local"),
     TypeError, r"unknown warehouse option\(s\) \['obs'\]"),
    ("map fields in random", lambda: WarehouseConfig.random(4, 4, 1, seed=0, spawns=[(0, 0)]),
     TypeError, r"random draws spawns; do not pass spawns="),
    ("map fields in from_ascii", lambda: WarehouseConfig.from_ascii(MAP, rows=4),
     TypeError, r"from_ascii takes rows from the map"),
    ("unknown preset", lambda: paper_case(6), ValueError, r"unknown paper case 6: the report has cases 1, 2, 3, 4 and 5"),
    ("preset zero", lambda: paper_case(0), ValueError, r"unknown paper case 0"),
    ("random_maps density too high", lambda: paper_case(2, random_maps=0.95),
     ValueError, r"random_maps must be None or an obstacle density in \[0, 0.9\], got 0.95"),
    ("random_maps negative", lambda: paper_case(2, random_maps=-0.1), ValueError, r"random_maps must be None"),
    ("random_maps on too small a grid", lambda: WarehouseConfig.from_ascii("A B", goals=[(0, 1), (0, 0)], random_maps=0.0),
     ValueError, r"random_maps draws 4 distinct spawn and delivery cells for 2 robots but the 1x2 grid has 2"),
    ("random_maps not a number", lambda: paper_case(2, random_maps="dense"), ValueError, r"random_maps must be None"),
    ("view_radius without local", lambda: paper_case(1, view_radius=3),
     ValueError, r"view_radius=3 only applies to observation='local'"),
    ("zero view_radius", lambda: paper_case(1, observation="local", view_radius=0),
     ValueError, r"view_radius must be >= 1, got 0"),
    ("zero max_cycles", lambda: paper_case(1, max_cycles=0), ValueError, r"max_cycles must be >= 1, got 0"),
    ("float max_cycles", lambda: paper_case(1, max_cycles=10.5), TypeError, r"max_cycles must be an int, got 10.5"),
    ("reward not a number", lambda: paper_case(1, reward_move="low"), TypeError, r"reward_move must be a finite number"),
    ("infinite reward", lambda: paper_case(1, reward_delivered=float("inf")),
     TypeError, r"reward_delivered must be a finite number"),
    ("fixed_agents not a bool", lambda: paper_case(1, fixed_agents=1), TypeError, r"fixed_agents must be True or False"),
    ("cell not a pair", lambda: WarehouseConfig(rows=2, cols=2, obstacles=[(0,)], spawns=[(0, 0)], goals=[(1, 1)]),
     TypeError, r"obstacles\[0\] must be a \(row, col\) pair"),
    ("float coordinates", lambda: WarehouseConfig(rows=2, cols=2, obstacles=[], spawns=[(0.0, 0)], goals=[(1, 1)]),
     TypeError, r"coordinates must be ints"),
    ("random map too small", lambda: WarehouseConfig.random(2, 2, 3, seed=0), ValueError, r"3 robots need 6 distinct"),
    ("random map bad density", lambda: WarehouseConfig.random(5, 5, 2, 1.5, seed=0),
     ValueError, r"density must be an obstacle density in \[0, 0.9\], got 1.5"),
    ("random map density not a number", lambda: WarehouseConfig.random(5, 5, 2, "dense", seed=0),
     ValueError, r"density must be an obstacle density in \[0, 0.9\], got 'dense'"),
    ("obstacle listed twice",
     lambda: WarehouseConfig(rows=2, cols=3, obstacles=[(1, 1), (0, 1), (1, 1)], spawns=[(0, 0)], goals=[(1, 2)]),
     ValueError, r"obstacles lists \(1, 1\) twice; list each obstacle cell once"),
    ("new size with the default map", lambda: WarehouseConfig(rows=5, cols=5),
     ValueError, r"obstacles\[1\] = \(4, 9\) is off the 5x5 grid .*WarehouseConfig.from_ascii or WarehouseConfig.random"),
]


@pytest.mark.parametrize(
    ("build", "error", "message"), [c[1:] for c in CONFIG_ERRORS], ids=[c[0] for c in CONFIG_ERRORS]
)
def test_bad_config_is_rejected_before_anything_is_built(build, error, message, worlds_built):
    with pytest.raises(error, match=message):
        build()
    assert worlds_built == []


ENV_ERRORS = [
    # name, env keyword arguments, exception, message fragment
    ("unknown option", {"max_steps": 10}, TypeError, r"unknown warehouse option\(s\) \['max_steps'\]; the options are"),
    ("unknown observation mode", {"observation": "pixels"}, ValueError, r"unknown observation 'pixels'"),
    ("view_radius without local", {"view_radius": 1}, ValueError, r"view_radius=1 only applies"),
    ("unknown render mode", {"render_mode": "svg"}, ValueError, r"unknown render_mode 'svg'"),
    ("bad random_maps density", {"random_maps": 2.0}, ValueError, r"random_maps must be None or an obstacle density"),
    ("config of the wrong type", {"config": {"rows": 3}}, TypeError, r"config must be a WarehouseConfig"),
]


@pytest.mark.parametrize("factory", [warehouse_env.env, warehouse_env.raw_env, warehouse_env.parallel_env])
@pytest.mark.parametrize(("kwargs", "error", "message"), [c[1:] for c in ENV_ERRORS], ids=[c[0] for c in ENV_ERRORS])
def test_bad_env_arguments_build_nothing(factory, kwargs, error, message, worlds_built):
    with pytest.raises(error, match=message):
        factory(**kwargs)
    assert worlds_built == []


# --- stepping ------------------------------------------------------------------------------------

BAD_ACTIONS = [
    # name, action, exception, message fragment
    ("too large", 4, ValueError, r"action for robot_0 must be in 0\.\.3 .*got 4"),
    ("negative", -1, ValueError, r"action for robot_0 must be in 0\.\.3 .*got -1"),
    ("numpy int too large", np.int64(7), ValueError, r"must be in 0\.\.3 .*got 7"),
    ("float", 1.0, TypeError, r"action for robot_0 must be an int 0\.\.3 .*got 1\.0 of type float"),
    ("str", "up", TypeError, r"must be an int 0\.\.3 .*got 'up' of type str"),
    ("bool", True, TypeError, r"must be an int 0\.\.3 .*got True of type bool"),
    ("numpy bool", np.True_, TypeError, r"must be an int 0\.\.3 .*of type bool"),
    ("numpy float", np.float32(2), TypeError, r"must be an int 0\.\.3 .*of type float32"),
    ("list", [0], TypeError, r"must be an int 0\.\.3 .*of type list"),
    ("None for a live robot", None, ValueError, r"robot_0 is still acting: None is only for robots whose termination"),
]


def _aec():
    env = warehouse_env.env(WarehouseConfig.from_ascii(MAP))
    env.reset(seed=0)
    return env


@pytest.mark.parametrize(("action", "error", "message"), [c[1:] for c in BAD_ACTIONS], ids=[c[0] for c in BAD_ACTIONS])
def test_bad_aec_action_changes_nothing(action, error, message):
    env = _aec()
    before = (env.agent_selection, env.state().copy(), {a: dict(i) for a, i in env.infos.items()})
    with pytest.raises(error, match=message):
        env.step(action)
    assert env.agent_selection == before[0]
    np.testing.assert_array_equal(env.state(), before[1])
    assert env.infos == before[2]
    env.step(0)
    assert env.infos["robot_0"]["position"] == (0, 1), "the env goes on after a rejected action"


@pytest.mark.parametrize(("action", "error", "message"), [c[1:] for c in BAD_ACTIONS], ids=[c[0] for c in BAD_ACTIONS])
def test_bad_parallel_action_moves_no_robot(action, error, message):
    env = warehouse_env.parallel_env(WarehouseConfig.from_ascii(MAP))
    env.reset(seed=0)
    state = env.state().copy()
    # robot_1's action is valid and comes later in the turn order; robot_0's is bad
    with pytest.raises(error, match=message):
        env.step({"robot_0": action, "robot_1": 0})
    np.testing.assert_array_equal(env.state(), state)
    env.step({"robot_0": 0, "robot_1": 0})
    assert env.state()[0, 1] == 1


PARALLEL_DICT_ERRORS = [
    ("not a dict", [0, 0], TypeError, r"actions must be a dict \{agent: int\}, got list"),
    ("missing robot", {"robot_0": 0}, ValueError, r"no action for robot_1"),
    ("unknown robot", {"robot_0": 0, "robot_1": 0, "robot_9": 0}, ValueError,
     r"actions given for \['robot_9'\], which are not robots of this env"),
    ("bad later action", {"robot_0": 0, "robot_1": 9}, ValueError, r"action for robot_1 must be in 0\.\.3"),
]


@pytest.mark.parametrize(
    ("actions", "error", "message"), [c[1:] for c in PARALLEL_DICT_ERRORS], ids=[c[0] for c in PARALLEL_DICT_ERRORS]
)
def test_bad_parallel_action_dict(actions, error, message):
    env = warehouse_env.parallel_env(WarehouseConfig.from_ascii(MAP))
    env.reset(seed=0)
    state = env.state().copy()
    with pytest.raises(error, match=message):
        env.step(actions)
    np.testing.assert_array_equal(env.state(), state)


def test_non_none_action_for_a_finished_robot():
    env = warehouse_env.env(WarehouseConfig.from_ascii("A a .\n. B b"))
    env.reset(seed=0)
    env.step(0)  # robot_0 delivers
    env.step(1)
    assert env.terminations["robot_0"]
    with pytest.raises(ValueError, match=r"robot_0 is terminated: step it with None"):
        env.step(0)
    assert "robot_0" in env.agents
    env.step(None)
    assert env.agents == ["robot_1"]


@pytest.mark.parametrize("form", ["aec", "parallel"])
def test_none_for_a_delivered_robot_with_fixed_agents(form):
    config = WarehouseConfig.from_ascii("A a .\n. B b", fixed_agents=True)
    message = r"robot_0 has delivered and, with fixed_agents=True, stays in agents as a no-op .* not None"
    if form == "aec":
        env = warehouse_env.env(config)
        env.reset(seed=0)
        env.step(0)  # robot_0 delivers
        env.step(2)  # robot_1 is blocked by the wall
        with pytest.raises(ValueError, match=message):
            env.step(None)
        env.step(1)  # any int goes, and is ignored
        assert env.infos["robot_0"]["position"] == (0, 1)
    else:
        env = warehouse_env.parallel_env(config)
        env.reset(seed=0)
        env.step({"robot_0": 0, "robot_1": 2})
        with pytest.raises(ValueError, match=message):
            env.step({"robot_0": None, "robot_1": 2})


def test_non_none_action_for_a_truncated_robot():
    env = warehouse_env.env(WarehouseConfig.from_ascii(MAP, max_cycles=1))
    env.reset(seed=0)
    env.step(1)
    env.step(2)
    with pytest.raises(ValueError, match=r"robot_0 is truncated: step it with None"):
        env.step(3)


@pytest.mark.parametrize("call", ["step", "observe", "state", "render", "episode_summary"])
def test_use_before_reset(call):
    env = warehouse_env.env(paper_case(1), render_mode="ansi")
    args = {"step": (0,), "observe": ("robot_0",), "state": (), "render": (), "episode_summary": ()}[call]
    with pytest.raises(RuntimeError, match=rf"call reset\(\) before {call}\(\)"):
        getattr(env, call)(*args)


@pytest.mark.parametrize("actions", [{"robot_0": 0}, {}], ids=["actions", "empty"])
def test_parallel_step_before_reset(actions):
    env = warehouse_env.parallel_env(paper_case(1))
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step\(\)"):
        env.step(actions)


def test_aec_step_after_the_episode():
    env = warehouse_env.env(WarehouseConfig.from_ascii("A a"))
    env.reset(seed=0)
    env.step(0)
    env.step(None)
    assert env.agents == []
    with pytest.raises(RuntimeError, match=r"the episode is over \(env.agents is empty\): call reset\(\)"):
        env.step(0)


@pytest.mark.parametrize("factory", [warehouse_env.env, warehouse_env.parallel_env])
def test_human_rendering_without_pygame_fails_when_the_env_is_made(factory, monkeypatch, worlds_built):
    monkeypatch.setitem(sys.modules, "pygame", None)  # what ``import pygame`` meets when it is not installed
    with pytest.raises(ImportError, match=r'render_mode="human" needs pygame: pip install "warehouse-env\[render\]"'):
        factory(paper_case(1), render_mode="human")
    assert worlds_built == []
    factory(paper_case(1), render_mode="rgb_array").reset(seed=0)  # the other modes need no pygame


@pytest.mark.parametrize("call", ["observe", "observation_space", "action_space"])
def test_an_unknown_robot_name_lists_the_robots(call):
    env = warehouse_env.env(paper_case(2))
    env.reset(seed=0)
    with pytest.raises(KeyError, match=r"'agent_0' is not a robot of this env: the robots are robot_0, robot_1"):
        getattr(env, call)("agent_0")
